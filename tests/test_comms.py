"""Communication graph (range + line of sight), components, groups and hop routes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.comms import BASE, comm_graph, components, groups, hop_path, linked
from protocol.geometry import distance, line_of_sight
from protocol.grid import OccupancyGrid


def _open(ny=20, nx=40, res=0.5) -> OccupancyGrid:
    return OccupancyGrid(np.zeros((ny, nx), dtype=bool), res)


def test_range_is_inclusive_and_enforced():
    g = _open()
    a = (1.25, 1.25)
    assert linked(g, a, (6.25, 1.25), 5.0)  # exactly at range
    assert not linked(g, a, (6.26, 1.25), 5.0)
    assert comm_graph(g, {0: a, 1: (6.25, 1.25)}, 5.0) == {0: {1}, 1: {0}}
    assert comm_graph(g, {0: a, 1: (6.26, 1.25)}, 5.0) == {0: set(), 1: set()}


def test_the_kept_graph_is_a_copy_and_is_kept_per_map():
    """The world and the radio ask for the same graph each tick: the second gets it from the
    first, but as a copy of its own, and a map that changed (a wall between) is asked anew."""
    g = _open()
    pos = {0: (1.25, 1.25), 1: (8.25, 1.25), BASE: (1.25, 3.25)}
    first = comm_graph(g, pos, 10.0)
    assert first == {BASE: {0, 1}, 0: {BASE, 1}, 1: {BASE, 0}}
    first[0].clear()
    assert comm_graph(g, pos, 10.0)[0] == {BASE, 1}
    occ = np.zeros((20, 40), dtype=bool)
    occ[:, 8] = True  # a wall at x = 4 m
    assert comm_graph(g.with_occupied(occ), pos, 10.0) == {BASE: {0}, 0: {BASE}, 1: set()}


def test_line_of_sight_is_required_within_range():
    occ = np.zeros((20, 40), dtype=bool)
    occ[0:15, 10] = True  # wall at x in [5.0, 5.5), y < 7.5
    g = OccupancyGrid(occ, 0.5)
    a, b = (2.25, 2.25), (8.25, 2.25)
    assert distance(a, b) < 10.0
    assert not linked(g, a, b, 10.0)
    assert comm_graph(g, {0: a, 1: b}, 10.0) == {0: set(), 1: set()}
    # over the top of the wall both can see each other
    c, d = (2.25, 8.25), (8.25, 8.25)
    assert comm_graph(g, {0: c, 1: d}, 10.0) == {0: {1}, 1: {0}}


def test_relay_around_a_corner():
    """base and agent 1 are separated by a wall; agent 0 at the corner sees both."""
    occ = np.zeros((20, 20), dtype=bool)
    occ[0:10, 5] = True  # wall x in [2.5, 3.0), y < 5
    g = OccupancyGrid(occ, 0.5)
    pos = {BASE: (1.25, 1.25), 0: (1.25, 7.25), 1: (6.25, 1.25)}
    adj = comm_graph(g, pos, 8.0)
    assert line_of_sight(g, pos[0], pos[1])
    assert adj == {BASE: {0}, 0: {BASE, 1}, 1: {0}}
    assert hop_path(adj, BASE, 1) == [BASE, 0, 1]
    assert components(adj) == [[BASE, 0, 1]]
    # shorter range: agent 0 loses agent 1 (distance ~7.8), the team splits
    adj = comm_graph(g, pos, 6.5)
    assert adj == {BASE: {0}, 0: {BASE}, 1: set()}
    assert groups(adj) == [[BASE, 0], [1]]
    assert hop_path(adj, BASE, 1) is None


_POS = st.dictionaries(
    st.integers(-1, 6),
    st.tuples(st.floats(0.0, 9.99), st.floats(0.0, 4.99)),
    max_size=8,
)
_OCC = st.lists(st.booleans(), min_size=200, max_size=200).map(lambda b: np.array(b).reshape(10, 20))


@settings(max_examples=60, deadline=None)
@given(_OCC, _POS, st.floats(0.5, 12.0))
def test_graph_is_symmetric_and_matches_linked(occ, pos, c_range):
    g = OccupancyGrid(occ, 0.5)
    adj = comm_graph(g, pos, c_range)
    assert set(adj) == set(pos)
    for n, nbrs in adj.items():
        assert n not in nbrs
        for m in nbrs:
            assert n in adj[m]
            assert distance(pos[n], pos[m]) <= c_range
            # either direction of the check may be the one the graph used
            assert line_of_sight(g, pos[n], pos[m]) or line_of_sight(g, pos[m], pos[n])
    for n in pos:
        for m in pos:
            if n < m:
                assert (m in adj[n]) == linked(g, pos[n], pos[m], c_range)


def test_empty_and_single_node_graphs():
    g = _open()
    assert comm_graph(g, {}, 5.0) == {}
    assert comm_graph(g, {3: (1.0, 1.0)}, 5.0) == {3: set()}


# --------------------------------------------------------------------------- components / groups


ADJ = {
    BASE: {0},
    0: {BASE, 1},
    1: {0},
    2: set(),
    5: {3},
    3: {5, 4},
    4: {3},
}


def test_components_sorted_and_ordered_by_smallest_member():
    assert components(ADJ) == [[BASE, 0, 1], [2], [3, 4, 5]]
    # insertion order does not matter
    assert components(dict(reversed(list(ADJ.items())))) == [[BASE, 0, 1], [2], [3, 4, 5]]


def test_components_partition_the_nodes():
    comps = components(ADJ)
    flat = [n for c in comps for n in c]
    assert sorted(flat) == sorted(ADJ) and len(flat) == len(set(flat))


def test_base_alone_is_not_a_group():
    adj = {BASE: set(), 0: {1}, 1: {0}, 2: set()}
    assert components(adj) == [[BASE], [0, 1], [2]]
    assert groups(adj) == [[0, 1], [2]]  # a lone agent is a group, the lone base is not
    assert groups({BASE: set()}) == []
    assert groups({}) == []


def test_base_with_agents_is_a_group():
    assert groups(ADJ) == [[BASE, 0, 1], [2], [3, 4, 5]]
    assert groups({BASE: {0}, 0: {BASE}}) == [[BASE, 0]]


# --------------------------------------------------------------------------- hop_path


def test_hop_path_takes_fewest_hops():
    # a long way round (BASE-0-1-2-3) and a short cut (BASE-4-3)
    adj = {BASE: {0, 4}, 0: {BASE, 1}, 1: {0, 2}, 2: {1, 3}, 3: {2, 4}, 4: {BASE, 3}}
    assert hop_path(adj, BASE, 3) == [BASE, 4, 3]
    assert hop_path(adj, 3, BASE) == [3, 4, BASE]
    assert hop_path(adj, 0, 2) == [0, 1, 2]


def test_hop_path_ties_break_deterministically():
    adj = {0: {2, 1}, 1: {0, 3}, 2: {0, 3}, 3: {1, 2}}
    assert hop_path(adj, 0, 3) == [0, 1, 3]  # lower id first among equal routes
    assert hop_path(adj, 3, 0) == [3, 1, 0]


@pytest.mark.parametrize(
    "src, dst, expected",
    [
        (1, 1, [1]),
        (BASE, 2, None),  # unreachable
        (BASE, 9, None),  # unknown node
        (9, BASE, None),
        (3, 5, [3, 5]),
        (BASE, 1, [BASE, 0, 1]),
    ],
)
def test_hop_path_edge_cases(src, dst, expected):
    assert hop_path(ADJ, src, dst) == expected
