"""Belief merge: any order of delivery gives the same belief."""

from __future__ import annotations

import hashlib

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from agent.belief import Belief, as_records, merge_records
from protocol.grid import OccupancyGrid
from protocol.lidar import cast

records = st.lists(
    st.tuples(
        st.integers(0, 4),
        st.integers(0, 4),
        st.booleans(),
        st.sampled_from([0.0, 0.2, 0.4, 1.0]),  # few times: ties happen and must be broken
        st.integers(-1, 3),
    ),
    max_size=12,
)


@settings(max_examples=200, deadline=None)
@given(records, records)
def test_merge_is_commutative(a, b):
    assert merge_records(merge_records({}, a), b) == merge_records(merge_records({}, b), a)


@settings(max_examples=200, deadline=None)
@given(records, records, records)
def test_merge_is_associative(a, b, c):
    left = merge_records(merge_records(merge_records({}, a), b), c)
    bc = merge_records(merge_records({}, b), c)
    right = merge_records(merge_records({}, a), [(r, c_, o, t, ob) for (r, c_), (t, ob, o) in bc.items()])
    assert left == right


@settings(max_examples=200, deadline=None)
@given(records)
def test_merge_is_idempotent(a):
    once = merge_records({}, a)
    assert merge_records(once, a) == once


@settings(max_examples=100, deadline=None)
@given(records, st.randoms(use_true_random=False))
def test_belief_grid_and_digest_do_not_depend_on_delivery_order(recs, rnd):
    prior = OccupancyGrid(np.zeros((5, 5), dtype=bool))
    one, two = Belief(prior), Belief(prior)
    one.merge(recs)
    shuffled = list(recs)
    rnd.shuffle(shuffled)
    for r in shuffled:  # one by one, in another order, some twice
        two.merge([r])
        two.merge([r])
    assert one.digest == two.digest
    assert (one.grid.occupied == two.grid.occupied).all()


@settings(max_examples=100, deadline=None)
@given(records, records)
def test_digest_is_the_text_of_the_records_held(a, b):
    """Whatever came before (records superseded, the digest asked for in between): the
    blake2b of the records held, in cell order, as the wire's plans tell it."""
    prior = OccupancyGrid(np.zeros((5, 5), dtype=bool))
    one = Belief(prior)
    one.merge(a)
    _ = one.digest
    one.merge(b)
    text = b"".join(f"{r},{c},{int(o)},{t!r},{ob};".encode() for r, c, o, t, ob in as_records(one.stamps))
    assert one.digest == hashlib.blake2b(text, digest_size=8).hexdigest()
    fresh = Belief(prior)
    fresh.merge(as_records(one.stamps))
    assert fresh.digest == one.digest


def test_newest_record_wins_and_merge_reports_only_news():
    prior = OccupancyGrid(np.zeros((5, 5), dtype=bool))
    b = Belief(prior)
    assert b.merge([(1, 1, True, 1.0, 0)]) == [(1, 1, True, 1.0, 0)]
    assert b.grid.occupied[1, 1]
    assert b.merge([(1, 1, False, 0.5, 3)]) == []  # older: ignored
    assert b.merge([(1, 1, False, 2.0, 3)]) == [(1, 1, False, 2.0, 3)]
    assert not b.grid.occupied[1, 1]
    assert b.merge([(9, 9, True, 5.0, 0)]) == []  # outside the map: dropped


def test_observe_records_exactly_the_cells_that_differ():
    occ = np.zeros((60, 60), dtype=bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    prior = OccupancyGrid(occ, 0.5)
    truth = prior.with_cells(np.arange(20, 24), np.full(4, 30), True)  # a new obstacle
    truth = truth.with_cells([0, 1], [10, 10], False)  # and a hole in the outer wall
    b = Belief(prior)
    ranges = cast(truth, 10.0, 10.0, 720, 30.0)
    new = b.observe(10.0, 10.0, ranges, 30.0, t=1.0, me=0)
    assert new, "the scan must reveal the new obstacle"
    for r, c, occupied, t, who in new:
        assert truth.occupied[r, c] == occupied != prior.occupied[r, c]
        assert (t, who) == (1.0, 0)
    assert b.observe(10.0, 10.0, ranges, 30.0, t=1.2, me=0) == []  # nothing new the second time


def test_a_still_robot_s_scan_is_examined_again_after_news_that_changed_the_map():
    occ = np.zeros((60, 60), dtype=bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    prior = OccupancyGrid(occ, 0.5)
    b = Belief(prior)
    ranges = cast(prior, 10.0, 10.0, 720, 30.0)
    assert b.observe(10.0, 10.0, ranges, 30.0, t=1.0, me=0) == []
    assert b.observe(10.0, 10.0, ranges, 30.0, t=1.2, me=0) == []  # the same scan: nothing new
    # a teammate's older news says a cell in plain sight is blocked: the scan now tells otherwise
    assert b.merge([(20, 25, True, 0.5, 3)])
    again = b.observe(10.0, 10.0, ranges, 30.0, t=1.4, me=0)
    assert (20, 25, False, 1.4, 0) in again and not b.grid.occupied[20, 25]


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_observe_examines_only_disagreeing_beams_yet_finds_every_difference(seed):
    from protocol.lidar import seen_cells

    rng = np.random.default_rng(seed)
    prior = OccupancyGrid(rng.random((50, 50)) < 0.08, 0.5)
    truth = prior.with_occupied(prior.occupied ^ (rng.random((50, 50)) < 0.05))
    x, y = rng.uniform(5, 20, size=2)
    ranges = cast(truth, x, y, 360, 12.0)
    b = Belief(prior)
    got = {(r, c, o) for r, c, o, _, _ in b.observe(x, y, ranges, 12.0, t=1.0, me=0)}
    (fr, fc), (hr, hc) = seen_cells(prior, x, y, ranges, 12.0)
    want = {(r, c, False) for r, c in zip(fr, fc, strict=True) if prior.occupied[r, c]}
    want |= {(r, c, True) for r, c in zip(hr, hc, strict=True) if not prior.occupied[r, c]}
    assert got == want


def test_confirm_records_every_watched_cell_the_scan_saw():
    """Watched cells (doors) seen in a scan are recorded whatever the belief says; only the
    beams pointing at one and reaching it are examined, and none seen is left out."""
    from protocol.lidar import seen_cells

    found = 0
    for seed in range(40):
        rng = np.random.default_rng(seed)
        occ = rng.random((50, 50)) < 0.1
        occ[:1, :] = occ[-1:, :] = occ[:, :1] = occ[:, -1:] = True
        prior = OccupancyGrid(occ, 0.5)
        truth = prior.with_occupied(prior.occupied ^ (rng.random((50, 50)) < 0.03))
        watch = np.nonzero(rng.random((50, 50)) < 0.15)
        x, y = rng.uniform(2, 23, size=2)
        ranges = cast(truth, x, y, 360, 12.0)
        got = Belief(prior, watch).confirm(x, y, ranges, 12.0, t=1.0, me=0)
        (fr, fc), (hr, hc) = seen_cells(prior, x, y, ranges, 12.0)  # every beam
        w = np.zeros(prior.shape, dtype=bool)
        w[watch] = True
        recs = []
        for rows, cols, occupied in ((fr, fc, False), (hr, hc, True)):
            cells = np.unique(np.stack([rows, cols], axis=1)[w[rows, cols]], axis=0)
            recs += [(int(r), int(c), occupied, 1.0, 0) for r, c in cells]
        assert got == Belief(prior, watch).merge(recs)
        found += len(got)
    assert found > 500


def _team(n: int):
    from agent.knowledge import NodeState
    from protocol.config import TeamConfig
    from protocol.mission import Mission

    occ = np.zeros((10, 10), dtype=bool)
    mission = Mission(OccupancyGrid(occ, 0.5), (0.5, 0.5), (4.5, 4.5), tuple((0.5, 0.5) for _ in range(n)),
                      TeamConfig(n_agents=n), 0.2, "pred")  # fmt: skip
    return [NodeState(i, mission) for i in range(n)]


def _holds_prefix(node, made: list[tuple]) -> bool:
    """Every record made by an observer up to the node's `held` of it is in the node's belief
    (or outdone there by a newer one of its cell)."""
    held, stamps = node.belief.held, node.belief.stamps
    for r, c, _occ, t, o in made:
        if t <= held.get(o, -1.0):
            st = stamps.get((r, c))
            if st is None or (st.t, st.observer) < (t, o):
                return False
    return True


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32))
def test_a_nodes_version_vector_never_claims_a_record_it_lacks(seed):
    """Packets are broadcast: whoever is in range hears one, though its records were chosen
    for the neighbours heard last tick; frames are lost; nodes join late. A version vector is
    a prefix (every record of the observer up to then is held), or a record below it is never
    sent again: wing trial 44 ran to the time limit so, one node lacking 67 records its
    vector said it held, its no-chain test finding a chain the others had ruled out."""
    import random

    rnd = random.Random(seed)
    n = 4
    nodes = _team(n)
    made: list[tuple] = []
    heard_last: dict[int, set[int]] = {i: set() for i in range(n)}
    for k in range(1, 40):
        t = k * 0.2
        for node in nodes:
            if rnd.random() < 0.3:
                rec = (rnd.randrange(10), rnd.randrange(10), rnd.random() < 0.5, t, node.me)
                node.belief.merge([rec])
                made.append(rec)
        up = {(a, b) for a in range(n) for b in range(n) if a != b and rnd.random() < 0.5}
        packets = []
        for node in nodes:
            node.neighbours = heard_last[node.me]
            packets.append(node.packet(k, 0.5, 0.5))
        heard_now: dict[int, set[int]] = {i: set() for i in range(n)}
        for pkt in packets:
            for node in nodes:
                if (pkt.src, node.me) in up:
                    node.hear(pkt)
                    heard_now[node.me].add(pkt.src)
        heard_last = heard_now
        assert all(_holds_prefix(node, made) for node in nodes)
    # links all up: the team converges on every record
    for k in range(40, 50):
        packets = []
        for node in nodes:
            node.neighbours = {j for j in range(n) if j != node.me}
            packets.append(node.packet(k, 0.5, 0.5))
        for pkt in packets:
            for node in nodes:
                if node.me != pkt.src:
                    node.hear(pkt)
    assert len({node.belief.digest for node in nodes}) == 1
    assert all(_holds_prefix(node, made) for node in nodes)


def test_records_merged_out_of_time_order_are_all_offered():
    """A record merged after a newer one of the same observer (another route brought it
    later) does not hide the newer one from a listener that holds neither."""
    b = Belief(OccupancyGrid(np.zeros((10, 10), dtype=bool), 0.5))
    b.merge([(1, 1, True, 5.0, 2)])
    b.merge([(2, 2, True, 1.0, 2)])
    assert {(r, c) for r, c, *_ in b.newer_than({2: 3.0})} == {(1, 1)}
