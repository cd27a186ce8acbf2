"""Pred, Search and the trapped routine on scripted scenes, run by the reference runner."""

from __future__ import annotations

import numpy as np
import pytest

from agent.knowledge import NodeState
from deploy.inproc import Trace, run_trial
from protocol.codec import encode
from protocol.config import RunConfig, TeamConfig
from protocol.grid import OccupancyGrid
from protocol.messages import Frame, Packet, RxBatch
from protocol.mission import Mission
from world_sim.scenario import ChangeEvent, Scenario
from world_sim.worldmap import Door, WorldMap


def boxed(ny: int, nx: int) -> np.ndarray:
    occ = np.zeros((ny, nx), dtype=bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    return occ


def fig2_scene() -> Scenario:
    """Like the paper's Fig. 2: a wall with two doors splits the way to the goal; door A
    (open on the prior map) closes and door B opens. Group 1, near the base, sees both;
    group 2, far beyond the wall, sees neither and believes the chain goes through A."""
    occ = boxed(60, 240)  # 120 m x 30 m
    occ[:, 80:82] = True  # wall at x = 40 m
    occ[6:14, 80:82] = False  # door A, y 3-7 m
    occ[46:54, 80:82] = False  # door B, y 23-27 m
    doors = (Door("A", (40, 3, 1, 4), True), Door("B", (40, 23, 1, 4), False))
    world = WorldMap("fig2", OccupancyGrid(occ, 0.5), doors, (5, 15), (115, 15))
    events = (ChangeEvent(0.0, "door-close", "A"), ChangeEvent(0.0, "door-open", "B"))
    team = ((8, 15), (20, 10), (30, 8), (85, 15), (98, 15), (110, 15))
    return Scenario(world, events, team, 0)


def fig2_config(strategy: str, **kw) -> RunConfig:
    return RunConfig(strategy=strategy, base=(5, 15), goal=(115, 15), team=TeamConfig(n_agents=6), **kw)


def test_pred_intercepts_the_group_that_heads_the_wrong_way_and_forms_one_chain():
    trace = Trace()
    r = run_trial(fig2_config("pred"), scenario=fig2_scene(), trace=trace)
    assert r.solvable and r.status == "success"
    assert r.groups.initial == 2 and r.groups.final == 1
    assert trace.intercepts > 0  # someone went out of its way to hand the news over
    assert len(r.chain) >= 4 and r.chain[-1].x == pytest.approx(115, abs=0.5)


def test_without_the_cycle_fix_pred_cycles_as_in_the_paper():
    fixed = run_trial(fig2_config("pred", time_limit=120.0), scenario=fig2_scene())
    cycling = run_trial(fig2_config("pred", time_limit=120.0, cycle_fix=False), scenario=fig2_scene())
    assert fixed.status == "success"
    assert cycling.status == "timeout" and cycling.distance_m > 2 * fixed.distance_m


def test_search_gathers_the_split_team_then_forms_the_chain():
    r = run_trial(fig2_config("search"), scenario=fig2_scene())
    assert r.status == "success" and r.reconnection_time_s is not None
    assert r.reconnection_time_s <= r.mission_time_s


def test_two_runs_of_one_scene_give_identical_results():
    a = run_trial(fig2_config("pred"), scenario=fig2_scene()).model_dump(exclude={"wall_s"})
    b = run_trial(fig2_config("pred"), scenario=fig2_scene()).model_dump(exclude={"wall_s"})
    assert a == b


def shut_room_scene() -> Scenario:
    """A robot in a room whose only door closes; the goal is in that room. A partition
    hides part of the room from where the robot stands, so it has to go and look."""
    occ = boxed(80, 80)  # 40 m x 40 m
    occ[40:42, 40:80] = True  # room x 20-40, y 20-40: bottom wall
    occ[40:80, 40:42] = True  # left wall
    occ[40:42, 56:64] = False  # door x 28-32
    occ[52:80, 60:62] = True  # partition x 30-31, y 26-40
    world = WorldMap("room", OccupancyGrid(occ, 0.5), (Door("d", (28, 20, 4, 1), True),), (5, 5), (36, 34))
    return Scenario(world, (ChangeEvent(0.0, "door-close", "d"),), ((24, 24), (10, 10), (14, 6)), 0)


@pytest.mark.parametrize("strategy", ["pred", "search"])
def test_a_robot_shut_in_a_room_tours_it_and_reports_itself_trapped(strategy):
    trace = Trace()
    cfg = RunConfig(strategy=strategy, base=(5, 5), goal=(36, 34), team=TeamConfig(n_agents=3))
    r = run_trial(cfg, scenario=shut_room_scene(), trace=trace)
    assert r.solvable is False and r.status == "infeasible"
    assert trace.status[0] == "trapped"
    path = np.asarray(trace.positions)[:, 0, :]
    toured = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
    assert toured > 5.0  # it went looking along its walls before giving up
    assert (path[:, 1] > 20.5).all()  # and never left the room


def test_team_knowledge_merges_the_same_whatever_the_order():
    occ = boxed(20, 20)
    mission = Mission(
        OccupancyGrid(occ, 0.5), (2, 2), (8, 8), ((2, 2), (3, 3), (4, 4)), TeamConfig(n_agents=3), 0.2, "pred"
    )
    pkts = [
        Packet(
            src=1,
            k=3,
            x=3,
            y=3,
            records=[(5, 5, True, 0.4, 1)],
            team=[(1, 3.0, 3.0, 0.6)],
            held={1: {1: 0.4}},
        ),
        Packet(
            src=2, k=4, x=4, y=4, records=[(5, 5, False, 0.8, 2)], team=[(1, 3.5, 3.0, 0.8)], missed={1: 0.2}
        ),
        Packet(
            src=2,
            k=5,
            x=4.5,
            y=4,
            records=[(6, 6, True, 1.0, 2)],
            team=[(2, 4.5, 4.0, 1.0)],
            held={2: {2: 1.0}},
        ),
    ]
    states = []
    for order in ([0, 1, 2], [2, 1, 0], [1, 2, 0, 1]):
        node = NodeState(0, mission)
        frames = [Frame(src=pkts[i].src, seq=s, k=5, payload=encode(pkts[i])) for s, i in enumerate(order)]
        node.hear_all(RxBatch(k=5, agent=0, frames=frames))
        states.append((node.belief.digest, node.poses, node.held, node.missed))
    assert states[0] == states[1] == states[2]


def walled_off_scene() -> Scenario:
    """Fig. 2's wall with both doors shut: door A closes, door B stays closed. Nobody sees
    it all at first: the group beyond the wall believes A open and B possibly open."""
    scene = fig2_scene()
    return Scenario(scene.world, (ChangeEvent(0.0, "door-close", "A"),), scene.agents, 0)


@pytest.mark.parametrize("strategy", ["pred", "search"])
def test_an_unsolvable_trial_ends_infeasible_once_every_agent_has_looked_or_been_told(strategy):
    trace = Trace()
    r = run_trial(fig2_config(strategy, time_limit=200.0), scenario=walled_off_scene(), trace=trace)
    assert r.solvable is False and r.status == "infeasible"
    assert set(trace.status.values()) <= {"infeasible", "trapped"}
    # the far group came within sight of the wall (x = 40 m, lidar 30 m) before it concluded
    far = np.asarray(trace.positions)[:, 3:, 0]
    assert far.min() < 70.0 and r.ticks * 0.2 < 120.0


def test_a_solvable_scene_is_never_concluded_infeasible_on_the_way():
    trace = Trace()
    r = run_trial(fig2_config("pred"), scenario=fig2_scene(), trace=trace)
    assert r.status == "success"
