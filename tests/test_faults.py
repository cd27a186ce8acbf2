"""Fault timelines, the operator's CLI forms, and the monitor's view (no bus needed)."""

from __future__ import annotations

import numpy as np
import pytest
from procs import relink

from deploy.faults import due, load_timeline
from deploy.monitor import View
from protocol.codec import encode
from protocol.grid import OccupancyGrid
from protocol.keys import Keys
from protocol.messages import AgentPose, LinkGraph, MapSnapshot, Telemetry, WorldState
from protocol.transport.session import SessionError, session_config
from world_sim.worldfile import WorldFileError


def test_a_timeline_loads_in_time_order(tmp_path):
    f = tmp_path / "t.yaml"
    f.write_text(
        "faults:\n"
        "  - {t: 20, kind: link-loss, p: 0.3}\n"
        "  - {t: 5, kind: door-close, door: d12}\n"
        "  - {t: 25, kind: jam, zone: [40, 40, 8]}\n"
        "  - {t: 30, kind: agent-freeze, agent: 2, seconds: 5}\n"
        "  - {t: 31, kind: partition, sides: [[0, 1, -1], [2, 3]]}\n"
        "  - {t: 40, kind: radio-clear}\n"
        "  - {t: 45, kind: router-restart}\n"
    )
    tl = load_timeline(f)
    assert [t for t, _ in tl] == [5, 20, 25, 30, 31, 40, 45]
    assert tl[-1][1].kind == "router-restart"
    assert tl[0][1].door == "d12" and tl[1][1].p == 0.3 and tl[3][1].seconds == 5
    assert due(tl, 0, 4.9) == 0 and due(tl, 0, 20.0) == 2 and due(tl, 2, 100) == 7


@pytest.mark.parametrize(
    "entry, line, words",
    [
        ("{t: 5, kind: door-slam, door: d1}", 3, "unknown fault 'door-slam'"),
        ("{t: 5, kind: door-close}", 3, "door-close needs `door`"),
        ("{t: 5, kind: link-loss, p: 1.5}", 3, "p"),
        ("{t: -1, kind: radio-clear}", 3, "t"),
        ("{t: 5, kind: agent-freeze, agent: 1}", 3, "needs `seconds`"),
        ("{t: 5, kind: jam, zone: [1, 2]}", 3, "zone"),
        ("{t: 5, kind: radio-clear, colour: red}", 3, "colour"),
    ],
)
def test_a_bad_timeline_names_file_line_and_problem(tmp_path, entry, line, words):
    f = tmp_path / "t.yaml"
    f.write_text(f"faults:\n  - {{t: 1, kind: radio-clear}}\n  - {entry}\n")
    with pytest.raises(WorldFileError) as info:
        load_timeline(f)
    msg = str(info.value)
    assert msg.startswith(f"{f}:{line}:") and words in msg and "\n" not in msg


@pytest.mark.e2e
def test_run_with_a_bad_timeline_is_one_line_exit_2(tmp_path):
    f = tmp_path / "t.yaml"
    f.write_text("faults:\n  - {t: 5, kind: door-close}\n")
    p = relink("run", "--faults", str(f), timeout=60)
    assert p.returncode == 2
    assert p.stderr.strip().count("\n") == 0 and "door-close needs `door`" in p.stderr
    assert "Traceback" not in p.stderr


@pytest.mark.parametrize("mode, ep", [("satellite", "tcp/127.0.0.1:7447"), ("client", "127.0.0.1:7447")])
def test_session_config_refuses_bad_mode_or_endpoint(mode, ep):
    with pytest.raises(SessionError):
        session_config(mode, connect=[ep])


def test_the_monitor_view_folds_what_it_sees():
    keys = Keys("m")
    view = View(keys)
    occ = np.zeros((40, 80), dtype=bool)
    occ[:, 40] = True
    g = OccupancyGrid(occ, 0.5, (0.0, 0.0))
    snap = MapSnapshot(
        version=1,
        k=0,
        rows=40,
        cols=80,
        resolution=0.5,
        origin=(0.0, 0.0),
        occupied=np.packbits(occ).tobytes(),
    )
    assert view.take(keys.map(), encode(snap), 0.0) is None
    assert np.array_equal(view.grid.occupied, g.occupied)
    for k in range(3):
        state = WorldState(
            k=k,
            t=0.2 * k,
            max_ticks=100,
            poses=[AgentPose(agent=0, x=5.0, y=5.0), AgentPose(agent=1, x=30.0, y=15.0)],
            status={0: "active", 1: "arrived"},
            map_version=1,
            distance_m=1.0,
            groups=2,
        )
        assert view.take(keys.state(), encode(state), 0.1 * k) == "state"
    view.take(keys.radio_links(), encode(LinkGraph(k=2, edges=[(-1, 0)])), 0.3)
    tel = Telemetry(k=2, agent=1, x=30.0, y=15.0, waypoint=(31.0, 15.0), status="arrived", mode="chain")
    view.take(keys.agent_status(1), encode(tel), 0.3)
    assert view.take(keys.state(), b"\x00garbage", 0.4) is None and view.bad == 1
    line = view.line()
    assert line.startswith("tick 2 t=0.4 s groups 2 agents 2 links 1 rate 10.0/s") and "1:arrived" in line
    art = view.ascii_map(cols=40)
    assert "0" in art and "1" in art and "#" in art
    assert view.agents[1].mode == "chain"
