"""Pred, Search and the trapped routine on scripted scenes, run by the reference runner."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from agent.knowledge import NodeState, Pose
from deploy.inproc import Trace, run_trial
from protocol.codec import encode
from protocol.config import RunConfig, TeamConfig
from protocol.grid import OccupancyGrid
from protocol.messages import Frame, GroupPlan, Packet, RxBatch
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


def test_without_the_cycle_fix_the_fig2_scene_still_forms_one_chain():
    """The paper's cycle (two agents sent to meet each other, swapping places for ever) does
    not arise here even without the fix: an agent that does not find its target where it
    looked counts it missed, and goes after it again only on news of it."""
    fixed = run_trial(fig2_config("pred", time_limit=120.0), scenario=fig2_scene())
    unfixed = run_trial(fig2_config("pred", time_limit=120.0, cycle_fix=False), scenario=fig2_scene())
    assert fixed.status == unfixed.status == "success"


def test_the_cycle_fix_leaves_the_chase_to_the_group_with_the_smaller_leader():
    """A cycle is detected when one of the other group was missed where we went to meet it;
    then the group whose leader has the larger id stops intercepting it and keeps its chain
    for the other to come to (the paper's proposal, end of Sect. 5)."""
    from agent.brain import Brain

    mission = Mission(
        OccupancyGrid(boxed(20, 40), 0.5), (2, 4), (16, 4), ((4, 4), (6, 4), (14, 4)),
        TeamConfig(n_agents=3), 0.2, "pred",
    )  # fmt: skip
    leader_of = {0: 0, 1: 0, 2: 2}  # groups {0, 1} and {2}
    late = Brain(2, mission)
    assert not late.strategy.interception.cycling(1, leader_of, {2})  # nobody missed: no cycle
    late.node.missed[0] = late.node.poses[0][2] + 1.0  # 0 looked for after its last news, missed
    assert late.strategy.interception.cycling(1, leader_of, {2})  # a cycle: group {2} keeps its chain
    early = Brain(0, mission)
    early.node.missed[2] = early.node.poses[2][2] + 1.0
    assert not early.strategy.interception.cycling(2, leader_of, {0, 1})  # the smaller leader's group goes on
    assert late.strategy.cycle_fix
    assert not Brain(2, replace(mission, cycle_fix=False)).strategy.cycle_fix  # --no-cycle-fix


def test_a_target_between_two_of_my_group_is_met_by_the_nearer_only():
    """Parent of one member and child of another, an agent of another group would be sent
    two interceptors carrying the same news: the nearer goes, the other keeps to its goal."""
    from agent.brain import Brain

    mission = Mission(
        OccupancyGrid(boxed(20, 80), 0.5), (2, 4), (36, 4), ((4, 4), (30, 4), (20, 4), (34, 4)),
        TeamConfig(n_agents=4), 0.2, "pred",
    )  # fmt: skip
    b = Brain(0, mission)
    routes = {
        0: [(18.0, 4.0, 2), (8.0, 4.0, -1)],  # 14 m to the point where 2 is met
        1: [(22.0, 4.0, 2), (28.0, 4.0, -1)],  # 8 m: the nearer
        3: [(33.0, 4.0, -1)],
    }
    sent = {a: list(legs) for a, legs in routes.items()}
    b.strategy.interception.one_interceptor_each(routes)
    assert routes == {0: [(8.0, 4.0, -1)], 1: [(22.0, 4.0, 2), (28.0, 4.0, -1)], 3: [(33.0, 4.0, -1)]}
    # one already on its way goes on, however far: chosen afresh, the one that left alone
    # would be sent back whenever it comes in range of the other (trial 8, agent 3 killed)
    b.strategy.interception.one_interceptor_each(sent, on={(0, 2)})
    assert sent == {0: [(18.0, 4.0, 2), (8.0, 4.0, -1)], 1: [(28.0, 4.0, -1)], 3: [(33.0, 4.0, -1)]}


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


def test_a_touring_robot_whose_way_news_walls_off_plans_its_way_again():
    """A robot touring the room it is shut in sees a box across the path to its viewpoint:
    it plans the path again round the box (it does not keep pushing into the box, touring
    for ever), or picks another viewpoint where the box walls that one off."""
    from agent.brain import Brain
    from protocol.geometry import line_of_sight

    scene = shut_room_scene()
    grid = scene.final_truth
    mission = Mission(grid, (5, 5), (36, 34), scene.agents, TeamConfig(n_agents=3), 0.2, "pred")
    brain = Brain(0, mission)
    tour = brain.strategy.trapped
    assert tour.step(grid)[1] == "touring"
    pose, ahead = brain.pose, tour.follower.remaining[0]
    d = float(np.hypot(ahead[0] - pose[0], ahead[1] - pose[1]))
    mid = (pose[0] + (ahead[0] - pose[0]) * 1.5 / d, pose[1] + (ahead[1] - pose[1]) * 1.5 / d)
    boxed_in = grid.with_cells(*grid.rect_cells(mid[0] - 0.5, mid[1] - 0.5, 1.0, 1.0), True)
    assert not line_of_sight(boxed_in, pose, ahead)  # the way it was going is walled
    wp, status = tour.step(boxed_in)
    assert status == "touring" and line_of_sight(boxed_in, pose, wp)
    way = [pose, *tour.follower.remaining]
    assert all(line_of_sight(boxed_in, a, b) for a, b in zip(way, way[1:], strict=False))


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


def test_a_nodes_packet_bytes_are_the_bytes_of_its_packet():
    occ = boxed(20, 20)
    mission = Mission(
        OccupancyGrid(occ, 0.5), (2, 2), (8, 8), ((2, 2), (3, 3), (4, 4)), TeamConfig(n_agents=3), 0.2, "pred"
    )
    node = NodeState(0, mission)
    heard = Packet(
        src=1, k=3, x=3, y=3, records=[(5, 5, True, 0.4, 1)], team=[(1, 3.0, 3.0, 0.6)], held={1: {1: 0.4}}
    )
    plans = [
        None,
        GroupPlan(leader=0, k=4, digest="d", ok=True, routes={0: [(4.0, 4.0, -1)], 1: [(3, 3, 2)]}),
        GroupPlan(leader=0, k=5, digest="e", ok=True, goals={0: (4, 4)}, order=[0]),
    ]
    for k, plan in enumerate([*plans, plans[1]], start=4):
        node.set_pose(2, 2, k * 0.2)  # ints where the packet holds floats
        node.belief.merge([(6, 6, True, k * 0.2, 0)])
        node.missed[2], node.silent[2] = 0.6, 0.6
        node.set_flag("trapped" if k % 2 else None)
        node.hear_all(RxBatch(k=k, agent=0, frames=[Frame(src=1, seq=0, k=k, payload=encode(heard))]))
        assert node.packet_bytes(k, 2, 2, plan) == encode(node.packet(k, 2, 2, plan))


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


@pytest.mark.e2e  # a whole office trial, about 14 s
def test_a_teammate_shut_in_does_not_make_pred_conclude_infeasible():
    """Office seed 57: an obstacle shuts agent 6 in; the shortest chain on what the team first
    believes needs all 7 agents, so Alg. 1 failed and every agent concluded `infeasible` at
    once, though Full forms a chain of 6 (through a door, a longer way with fewer turns)."""
    r = run_trial(RunConfig(seed=57, strategy="pred"))
    assert r.solvable and r.status == "success"


def corridor_grid() -> OccupancyGrid:
    occ = boxed(12, 240)  # 120 m x 6 m, open from end to end
    return OccupancyGrid(occ, 0.5)


def test_agents_strung_along_a_corridor_keep_their_order_to_the_goals():
    """Any assignment of agents in a line to goals further along it costs the same total; the
    tie goes to the one that keeps their order, so a replan a step later picks it again."""
    from agent.chain import plan_chain

    grid = corridor_grid()
    picks = []
    for step in (0.0, 0.4, 0.8, 1.2):
        agents = {a: (4.0 + 2 * a + step, 3.0) for a in range(4)}
        plan = plan_chain(grid, agents, (2.0, 3.0), (115.0, 3.0), 30.0)
        assert plan.ok
        picks.append(dict(plan.assignment))
        xs = [plan.goal_of(a)[0] for a in sorted(agents)]
        assert xs == sorted(xs)  # the agent ahead takes the goal ahead
    assert all(p == picks[0] for p in picks)


def test_a_replan_keeps_the_goal_an_agent_heads_for_unless_another_is_clearly_better():
    from agent.chain import plan_chain

    grid = corridor_grid()
    base, goal = (2.0, 3.0), (60.0, 3.0)
    first = plan_chain(grid, {0: (40.0, 3.0), 1: (44.0, 3.0)}, base, goal, 30.0)
    near, far = sorted(first.goals)
    assert first.goal_of(1) == far  # the agent ahead takes the goal ahead
    # 0 was sent to the far goal (say, after an interception): a bit behind 1, it keeps it,
    # the swap would save 8 m, less than STICKY
    prefer = {0: far, 1: near}
    kept = plan_chain(grid, {0: (40.0, 3.0), 1: (44.0, 3.0)}, base, goal, 30.0, prefer=prefer)
    assert kept.goal_of(0) == far and kept.goal_of(1) == near
    # with 1 beyond the far goal and 0 back at the base, the swap saves far more: it is made
    moved = plan_chain(grid, {0: (4.0, 3.0), 1: (70.0, 3.0)}, base, goal, 30.0, prefer=prefer)
    assert moved.goal_of(0) == near and moved.goal_of(1) == far


def test_an_agent_flickering_at_the_edge_of_a_link_stays_in_the_group():
    """A link that drops for a tick does not split the group (nor replan it): the group is
    whoever was connected during the last GROUP_MEMORY ticks."""
    from agent.brain import Brain
    from agent.strategies.group import GROUP_MEMORY

    occ = boxed(20, 20)
    mission = Mission(
        OccupancyGrid(occ, 0.5), (2, 2), (8, 8), ((2, 2), (3, 3), (4, 4)), TeamConfig(n_agents=3), 0.2, "pred"
    )
    brain = Brain(0, mission)
    seen = []
    for k, nbrs in [(1, {1}), (2, set()), (3, {1}), (4, set()), (4 + GROUP_MEMORY, set())]:
        brain.k = k
        brain.node.neighbours = nbrs
        seen.append(brain.strategy.view.members())
    assert seen[:4] == [{0, 1}] * 4
    assert seen[4] == {0}


def test_a_group_whose_member_waits_for_a_missing_neighbour_gives_up_the_whole_team_plan():
    """Chain 0-1-2 of a whole-team plan; 0 (the leader) and 1 wait at their goals, 2 is
    elsewhere. The leader's own neighbour is with it, its member's is not: the group gives
    the plan up after STALL s. Members follow their leader, so a member's stall alone
    (before session 8) left the group waiting for 2 for ever."""
    from agent.brain import Brain
    from agent.strategies.teamplans import STALL, plan_id
    from protocol.messages import GroupPlan

    goals = {0: (4.0, 4.0), 1: (8.0, 4.0), 2: (12.0, 4.0)}
    mission = Mission(
        OccupancyGrid(boxed(20, 40), 0.5), (2, 4), (12, 4), (goals[0], goals[1], (16, 8)),
        TeamConfig(n_agents=3), 0.2, "pred",
    )  # fmt: skip
    brain = Brain(0, mission)
    routes = {a: [(*g, -1)] for a, g in goals.items()}
    plan = GroupPlan(leader=0, k=0, digest="d", ok=True, routes=routes, goals=goals, order=[0, 1, 2])
    strategy = brain.strategy
    for k in (1, 2, int(STALL / mission.dt) + 3):
        brain.k = k
        strategy.team.watch_for_stall(plan, {0, 1}, "arrived")
    assert plan_id(plan) in strategy.team.abandoned
    # with 2 with us nothing is missing: the plan is kept
    brain2 = Brain(0, mission)
    brain2.node.poses[2] = Pose(*goals[2], 0.0)
    for k in (1, 2, int(STALL / mission.dt) + 3):
        brain2.k = k
        brain2.strategy.team.watch_for_stall(plan, {0, 1, 2}, "arrived")
    assert plan_id(plan) not in brain2.strategy.team.abandoned


def test_a_spare_goes_to_look_for_a_relay_of_another_group_long_overdue_at_its_goal():
    """My group of one is a spare in the chain it plans; agent 1 of another group is to hold
    the relay point at (30, 5). Before it is due there the spare stays put; OVERDUE_SLACK s
    after, it goes to the end of 1's predicted path (and then back): two groups that each
    count on the other to fill a relay point otherwise wait for ever (trial 61, with
    interceptions at the path's end, timed out so)."""
    from agent.brain import Brain
    from agent.chain import ChainPlan
    from agent.strategies.pred.interception import OVERDUE_SLACK

    mission = Mission(
        OccupancyGrid(boxed(20, 100), 0.5), (2, 5), (45, 5), ((4, 5), (10, 5)), TeamConfig(n_agents=2), 0.2,
        "pred",
    )  # fmt: skip
    path = ((10.0, 5.0), (30.0, 5.0))
    theirs = ChainPlan(True, None, path, ((30.0, 5.0),), {1: 0}, {1: path})
    mine = ChainPlan(True, None, path, ((30.0, 5.0),), {1: 0}, {})
    brain = Brain(0, mission)
    due = 20.0 / mission.team.speed  # news of 1 at t = 0, 20 m to go
    seen = []
    for t in (due + OVERDUE_SLACK - 1, due + OVERDUE_SLACK + 1):
        brain.k = round(t / mission.dt)
        routes: dict = {}
        brain.strategy.interception.send_spares(routes, mine, {0}, {1: theirs}, {1: due}, brain.belief.grid)
        seen.append(routes[0])
    assert seen[0] == [(4.0, 5.0, -1)]
    assert seen[1] == [(30.0, 5.0, 1), (4.0, 5.0, -1)]


def hall_scene(team) -> Scenario:
    """An open hall, 120 m x 30 m, base at one end and goal at the other: four hops of the
    30 m range, so a chain needs four of the team."""
    world = WorldMap("hall", OccupancyGrid(boxed(60, 240), 0.5), (), (5, 15), (115, 15))
    return Scenario(world, (), tuple(team), 0)


def test_pred_forms_the_chain_without_an_agent_whose_process_died():
    """Agent 2 dies a second in, in the middle of its group: the others find it silent where
    they should hear it, stop counting on it, and form the chain with the four left."""
    team = [(8, 15), (10, 12), (12, 15), (10, 18), (14, 12)]
    config = RunConfig(strategy="pred", base=(5, 15), goal=(115, 15), team=TeamConfig(n_agents=5))
    alive = run_trial(config, scenario=hall_scene(team))
    dead = run_trial(config, scenario=hall_scene(team), kills={2: 5})
    assert alive.status == "success" and 2 in [link.agent for link in alive.chain]
    assert dead.status == "success"
    assert [f.kind for f in dead.faults] == ["agent-dead", "radio-off"]
    assert 2 not in [link.agent for link in dead.chain]


@pytest.mark.e2e  # a whole office trial, about 6 s
def test_pred_goes_on_without_a_relay_that_died_out_of_everyones_hearing():
    """Trial 8, agent 3 dies 6 s in, on its way up the corridor and out of everyone's range:
    nobody can find it silent from where it was (it may have gone anywhere since), and the
    team waited on it as a relay until the time ran out (session 7). Long past the time it
    was due, it is looked for (a spare goes to where it was to be; a group at its goals with
    a chain neighbour missing gives the plan up), not found, and the chain is formed without
    it."""
    result = run_trial(RunConfig(seed=8, strategy="pred"), kills={3: 30})
    assert result.status == "success"
    assert 3 not in [link.agent for link in result.chain]


def test_pred_concludes_infeasible_when_the_team_left_is_too_small():
    team = [(8, 15), (10, 12), (12, 15), (10, 18)]
    config = RunConfig(strategy="pred", base=(5, 15), goal=(115, 15), team=TeamConfig(n_agents=4))
    assert run_trial(config, scenario=hall_scene(team)).status == "success"
    assert run_trial(config, scenario=hall_scene(team), kills={1: 5}).status == "infeasible"


def shortcut_scene() -> Scenario:
    """Fig. 2's wall, door A open and staying so; door B, straight on the way to the goal,
    opens. The group near the base sees B open and would find a shorter chain through it;
    the group beyond the wall does not, and keeps to the chain through A."""
    scene = fig2_scene()
    occ = boxed(60, 240)
    occ[:, 80:82] = True
    occ[6:14, 80:82] = False  # door A, y 3-7 m
    occ[26:34, 80:82] = False  # door B, y 13-17 m, closed on the prior map (its state below)
    doors = (Door("A", (40, 3, 1, 4), True), Door("B", (40, 13, 1, 4), False))
    world = WorldMap("shortcut", OccupancyGrid(occ, 0.5), doors, (5, 15), (115, 15))
    return Scenario(world, (ChangeEvent(0.0, "door-open", "B"),), scene.agents, 0)


def test_news_that_leaves_the_deployment_chain_standing_sends_nobody_to_tell_it():
    trace = Trace()
    r = run_trial(fig2_config("pred"), scenario=shortcut_scene(), trace=trace)
    assert r.solvable and r.status == "success"
    assert trace.intercepts == 0  # the chain through A holds: nobody goes back and forth
    # the chain the team was deployed on, through door A (y 3-7 m)
    assert any(abs(hop.x - 40) < 8 and hop.y < 9 for hop in r.chain)


def test_a_prepared_brain_marches_the_prior_plans_before_its_first_step_and_steps_the_same():
    """`Brain.prepare` (an agent process calls it before it says it is up) moves the work
    that needs the mission alone out of the first tick, and changes nothing the step gives."""
    from agent.brain import Brain
    from agent.fields import FieldCache
    from world_sim.scenario import mission_of
    from world_sim.world import World

    config, scene = fig2_config("pred"), fig2_scene()
    mission = mission_of(scene, config)
    _, observations = World(scene, config).reset()
    for me in (0, 3):
        prepared, cold = Brain(me, mission, FieldCache()), Brain(me, mission, FieldCache())
        prepared.prepare()
        ahead = prepared.cache.computed
        assert ahead >= 2  # the deployment plan on the prior: the goal's field and a relay goal's
        inbox = RxBatch(k=0, agent=me, frames=[])
        assert prepared.step(observations[me], inbox) == cold.step(observations[me], inbox)
        # the same fields, only earlier, or fewer: the chain found on the prior stands for the
        # first conclusion test, which then marches nothing
        assert prepared.cache.computed <= cold.cache.computed
        assert prepared.strategy.team.deployment() == cold.strategy.team.deployment()


def test_where_alg1_has_no_chain_on_what_is_known_the_group_looks_at_unseen_doors_before_the_long_way_round():
    """A corridor cut by its fire door; the way round through rooms needs all ten robots.
    Alg. 1 on the belief finds no chain. With the fire door in the building plan and never
    looked at, the optimistic belief has it open: the plan is Alg. 1's down the corridor (go
    and look). With no door to look at, the plan is the chain of the fewest robots, round
    through the rooms, and no agent concludes there is none."""
    from agent.brain import Brain
    from agent.existence import min_chain
    from agent.fields import FieldCache
    from tests.scenes import BASE, FIRE_DOOR, GOAL, corridor_cut

    grid = corridor_cut()
    start = tuple((3.0 + i, 3.0) for i in range(10))
    team = TeamConfig(n_agents=10, c_range=12.0)
    for doors in ((FIRE_DOOR,), ()):
        brain = Brain(0, Mission(grid, BASE, GOAL, start, team, 0.2, "pred", doors=doors))
        positions = dict(enumerate(start))
        assert not brain.strategy.chain_plan(positions, fewest=False).ok  # Alg. 1 on the belief
        plan = brain.strategy.chain_or_optimistic(positions)
        assert plan.ok
        if doors:
            assert len(plan.goals) < 10 and all(y < 5.0 for _, y in plan.goals)  # along the corridor
        else:
            assert plan.goals == min_chain(grid, BASE, GOAL, 12.0, 10, FieldCache())
            assert not brain.strategy.no_chain()


@pytest.mark.parametrize("strategy", ["pred", "search"])
def test_an_agent_that_concluded_goes_on_to_a_groupmate_that_lacks_its_records(strategy):
    """A hall too long for a team of two (four hops of the 30 m range): the team has no chain.
    Agent 1 joined my group for a tick at the edge of a link, and a packet's records are
    chosen for the neighbours heard the tick before, so it holds none of mine: I go on to it
    with the news; once it is known to hold my records, my group carries the rest and I stay.
    Stopping at the first tick of contact, the two met and parted, each time without the
    news, until the time ran out (tunnels trial 30)."""
    from agent.brain import Brain

    mission = Mission(
        OccupancyGrid(boxed(60, 240), 0.5), (5, 15), (115, 15), ((8, 15), (30, 15)),
        TeamConfig(n_agents=2), 0.2, strategy,
    )  # fmt: skip
    b = Brain(0, mission)
    b.belief.merge([(30, 100, True, 1.0, 0)])  # something I saw that 1 has not heard
    assert b.strategy.no_chain()
    wp, status = b.strategy.conclude({0, 1})
    assert status == "infeasible" and wp != b.pose and wp[0] > b.pose[0]  # on its way to 1
    assert b.strategy.legs[0].target == 1
    b.node.held[1] = dict(b.belief.held)  # 1 is known to hold all I hold now
    wp, status = b.strategy.conclude({0, 1})
    assert status == "infeasible" and wp == b.pose  # nobody left to tell: it stays
