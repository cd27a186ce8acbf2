"""The World core: motion, collisions, change events, sensing and the ground-truth metrics."""

from __future__ import annotations

import numpy as np
import pytest

from protocol.config import RunConfig
from protocol.geometry import distance
from protocol.grid import OccupancyGrid
from protocol.messages import Command
from world_sim.scenario import ChangeEvent, Scenario
from world_sim.world import World
from world_sim.worldmap import Door, WorldMap


def small_world() -> WorldMap:
    occ = np.zeros((80, 80), dtype=bool)  # 40 m x 40 m
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    occ[40:42, :] = True  # wall at y = 20 m
    occ[40:42, 20:28] = False  # doorway x in [10, 14)
    return WorldMap(
        "small", OccupancyGrid(occ, 0.5), (Door("d", (10.0, 20.0, 4.0, 1.0), True),), (5, 5), (12, 35)
    )


def command(k, i, x, y, status="active"):
    return Command(k=k, agent=i, x=x, y=y, status=status)


def test_agents_move_at_most_speed_dt_and_stop_before_a_true_obstacle():
    sc = Scenario(small_world(), (), ((5.0, 17.0),), 0)
    w = World(sc, RunConfig())
    w.reset()
    w.step({0: command(0, 0, 5.0, 40.0)})  # straight at the wall, far away
    assert distance((5.0, 17.0), w.positions[0]) == pytest.approx(0.4)
    for k in range(1, 20):
        w.step({0: command(k, 0, 5.0, 40.0)})
    x, y = w.positions[0]
    assert 19.9 < y < 20.0 and w.truth.is_free(x, y)
    assert w.travelled == pytest.approx(y - 17.0)


def test_a_door_closing_at_its_time_changes_the_truth_then_and_not_before():
    sc = Scenario(small_world(), (ChangeEvent(1.0, "door-close", "d"),), ((12.0, 15.0),), 0)
    w = World(sc, RunConfig())
    tick, _ = w.reset()
    assert w.truth.is_free(12.0, 20.5) and tick.map_version == 0
    for k in range(4):
        tick, _ = w.step({0: command(k, 0, 12.0, 15.0)})
        assert w.truth.is_free(12.0, 20.5)
    tick, _ = w.step({0: command(4, 0, 12.0, 15.0)})  # t = 1.0
    assert not w.truth.is_free(12.0, 20.5) and tick.map_version == 1


def test_observation_carries_pose_and_a_scan_of_the_true_map():
    sc = Scenario(
        small_world(), (ChangeEvent(0.0, "obstacle", rect=(20.0, 4.0, 2.0, 2.0)),), ((10.0, 5.0),), 0
    )
    w = World(sc, RunConfig())
    _, obs = w.reset()
    o = obs[0]
    ranges = np.frombuffer(o.ranges, dtype="<f4")
    assert (o.x, o.y) == (10.0, 5.0) and len(ranges) == 720
    east = int(round((0.0 - o.angle_min) / o.angle_increment))  # beam at angle 0
    assert ranges[east] == pytest.approx(10.0, abs=0.5)  # the new obstacle at x = 20
    assert o.revealed is None  # only the Full baseline is told the truth


def test_full_baseline_is_revealed_exactly_the_changed_cells():
    sc = Scenario(small_world(), (ChangeEvent(0.0, "door-close", "d"),), ((10.0, 5.0),), 0)
    w = World(sc, RunConfig(), reveal_truth=True)
    _, obs = w.reset()
    cells = {(r, c) for r, c, occ, _, _ in obs[0].revealed}
    rows, cols = sc.world.door_cells("d")
    assert cells == set(zip(rows.tolist(), cols.tolist(), strict=True))
    assert all(occ for _, _, occ, _, _ in obs[0].revealed)
    _, obs = w.step({})
    assert obs[0].revealed is None  # nothing new


def test_groups_count_components_holding_an_agent_and_reconnection_is_recorded():
    # 0 and 1 see each other below the wall; 2 is above it, out of sight
    sc = Scenario(small_world(), (), ((6.0, 10.0), (30.0, 10.0), (30.0, 35.0)), 0)
    w = World(sc, RunConfig())
    w.reset()
    assert w.metrics.groups_initial == 2 and w.metrics.reconnection_time is None
    for k in range(200):  # 2 walks down through the doorway to its team
        target = (12.0, 30.0) if w.positions[2][1] > 25.0 and w.positions[2][0] > 12.5 else (12.0, 10.0)
        w.step({2: command(k, 2, *target)})
        if w.metrics.reconnection_time is not None:
            break
    assert w.metrics.groups_final == 1 and w.metrics.reconnection_time == pytest.approx(w.t)


def test_mission_succeeds_when_the_agent_at_the_goal_reaches_the_base_through_the_chain():
    sc = Scenario(small_world(), (ChangeEvent(0.0, "door-close", "d"),), ((12.0, 18.0), (12.0, 35.0)), 0)
    w = World(sc, RunConfig())
    w.reset()
    assert w.metrics.groups_initial == 2 and not w.done  # the closed door separates them
    w2 = World(Scenario(small_world(), (), ((12.0, 18.0), (12.0, 35.0)), 0), RunConfig())
    w2.reset()
    assert w2.done and w2.outcome == "success" and w2.metrics.mission_time == 0.0
    assert [a for a, _, _ in w2.metrics.chain] == [0, 1]


def test_trial_ends_infeasible_when_every_agent_concludes_and_times_out_at_the_limit():
    sc = Scenario(small_world(), (ChangeEvent(0.0, "door-close", "d"),), ((12.0, 18.0), (12.0, 35.0)), 0)
    w = World(sc, RunConfig())
    w.reset()
    w.step({0: command(0, 0, 12, 18, "infeasible"), 1: command(0, 1, 12, 35, "active")})
    assert not w.done
    w.step({0: command(1, 0, 12, 18, "infeasible"), 1: command(1, 1, 12, 35, "infeasible")})
    assert w.outcome == "infeasible" and w.end_time == pytest.approx(0.2)
    w = World(sc, RunConfig(time_limit=1.0))
    w.reset()
    for _k in range(5):
        w.step({})
    assert w.outcome == "timeout" and w.k == 5
