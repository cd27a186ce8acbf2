"""The radio core: range and line of sight, then faults, bandwidth, loss and latency."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.grid import OccupancyGrid
from protocol.messages import Fault, Frame
from radio.links import deliver
from radio.model import Radio, RadioSettings

OPEN = OccupancyGrid(np.zeros((100, 100), dtype=bool), 0.5, (0.0, 0.0))
# a line of nodes 10 m apart: each hears the ones within 30 m
LINE = {i: (5.0 + 10.0 * i, 25.0) for i in range(5)} | {-1: (1.0, 25.0)}


def frames_of(nodes, k=0, size=10, per_node=1):
    return [Frame(src=n, seq=s, k=k, payload=bytes(size)) for n in nodes for s in range(per_node)]


def heard(inbox):
    return {n: sorted({f.src for f in fs}) for n, fs in inbox.items()}


@settings(max_examples=40, deadline=None)
@given(
    st.dictionaries(
        st.integers(-1, 6),
        st.tuples(st.floats(0.5, 49.5), st.floats(0.5, 49.5)),
        min_size=2,
        max_size=8,
    ),
    st.integers(0, 3),
)
def test_without_faults_it_delivers_what_the_link_core_does(positions, per_node):
    walls = OPEN.occupied.copy()
    walls[:, 48:52] = True
    walls[40:60, 48:52] = False  # a door in the middle of a wall
    grid = OccupancyGrid(walls, 0.5, (0.0, 0.0))
    frames = frames_of(sorted(positions), per_node=per_node)
    for ideal in (False, True):
        radio = Radio(30.0, ideal=ideal)
        state = radio.rng.bit_generator.state
        inbox, graph = radio.step(1, frames, positions, grid)
        assert inbox == deliver(frames, positions, grid, 30.0, ideal=ideal)
        assert radio.rng.bit_generator.state == state  # no loss, no random number drawn
        assert all(a < b for a, b in graph.edges)


def test_range_decides_who_hears_whom():
    inbox, graph = Radio(30.0).step(1, frames_of(LINE), LINE, OPEN)
    assert heard(inbox)[0] == [-1, 1, 2, 3]
    assert heard(inbox)[4] == [1, 2, 3]
    assert (0, 4) not in graph.edges and (0, 3) in graph.edges


def test_radio_off_partition_and_jam():
    radio = Radio(30.0)
    radio.apply(Fault(kind="radio-off", agent=2))
    inbox, _ = radio.step(1, frames_of(LINE), LINE, OPEN)
    assert 2 not in heard(inbox)[1] and heard(inbox)[2] == []
    radio.apply(Fault(kind="radio-on", agent=2))
    radio.apply(Fault(kind="partition", sides=[[-1, 0, 1], [2, 3, 4]]))
    inbox, graph = radio.step(2, frames_of(LINE, k=1), LINE, OPEN)
    assert heard(inbox)[1] == [-1, 0] and heard(inbox)[2] == [3, 4]
    assert all((a in (-1, 0, 1)) == (b in (-1, 0, 1)) for a, b in graph.edges)
    radio.apply(Fault(kind="radio-clear"))
    radio.apply(Fault(kind="jam", zone=(45.0, 25.0, 2.0)))  # covers node 4 only
    inbox, _ = radio.step(3, frames_of(LINE, k=2), LINE, OPEN)
    assert heard(inbox)[4] == [] and 4 not in heard(inbox)[3]
    counters = radio.counters
    assert counters[(2, 1)]["radio-off"] == 1 and counters[(2, 1)]["partition"] == 1
    assert counters[(4, 3)]["jam"] == 1
    assert all(
        c["sent"] == c["delivered"] + sum(c[r] for r in ("radio-off", "partition", "jam"))
        for c in counters.values()
    )
    assert not radio.apply(Fault(kind="door-close", door="d1"))  # not the radio's business


def test_loss_drops_about_p_and_is_seeded():
    def run(seed):
        radio = Radio(30.0, settings=RadioSettings(loss=0.3), rng=np.random.default_rng(seed))
        total = 0
        for k in range(1, 201):
            inbox, _ = radio.step(k, frames_of(LINE, k=k - 1), LINE, OPEN)
            total += sum(len(v) for v in inbox.values())
        return total, radio

    total, radio = run(1)
    sent = sum(c["sent"] for c in radio.counters.values())
    lost = sum(c["loss"] for c in radio.counters.values())
    assert total + lost == sent
    assert 0.25 < lost / sent < 0.35
    assert run(1)[0] == total and run(2)[0] != total


def test_latency_delays_frames_by_whole_ticks():
    radio = Radio(30.0, settings=RadioSettings(latency=2))
    got = []
    for k in range(1, 6):
        inbox, _ = radio.step(k, frames_of([0], k=k - 1), {0: (5.0, 25.0), 1: (15.0, 25.0)}, OPEN)
        got.append([f.k for f in inbox[1]])
    assert got == [[], [], [0], [1], [2]]


def test_bandwidth_caps_what_a_sender_puts_on_the_air():
    radio = Radio(30.0, settings=RadioSettings(bandwidth=25))
    inbox, _ = radio.step(1, frames_of([0], size=10, per_node=4), {0: (5.0, 25.0), 1: (15.0, 25.0)}, OPEN)
    assert [f.seq for f in inbox[1]] == [0, 1]  # 10 + 10 bytes fit, the third frame does not
    assert radio.counters[(0, 1)]["bandwidth"] == 2


@pytest.mark.parametrize(
    "kwargs", [{"loss": -0.1}, {"loss": 1.5}, {"latency": -1}, {"bandwidth": 0}], ids=str
)
def test_bad_settings_are_refused_with_a_reason(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        RadioSettings(**kwargs)
