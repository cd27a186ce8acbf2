"""Planning costs on the office map (200 x 200 cells): one distance field, one Alg. 1 plan
for 7 agents cold (no cached field) and warm (same map, agents moved). Run by hand:

    python bench/planning.py [--repeats 30]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np

from agent.chain import plan_chain
from agent.fields import FieldCache, distance_field
from deploy.inproc import trial_world
from deploy.trials import generate
from protocol.config import RunConfig


def full_plan(grid, agents, w, c, cache):
    """Alg. 1 including line 4 (every assigned agent's path): paths are lazy otherwise."""
    plan = plan_chain(grid, agents, w.base, w.goal, c, cache)
    for a in plan.assignment:
        plan.paths[a]
    return plan


def median_ms(fn, repeats: int) -> tuple[float, float]:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times), float(np.percentile(times, 90))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30)
    args = ap.parse_args()
    # the first trial with a chain on its true map: a failed plan would time the wrong thing
    world = trial_world(RunConfig())
    for seed in range(100):
        config = RunConfig(strategy="full", seed=seed)
        scenario = generate(world, config)
        grid, w = scenario.final_truth, scenario.world
        if plan_chain(grid, dict(enumerate(scenario.agents)), w.base, w.goal, config.team.c_range).ok:
            break
    agents = dict(enumerate(scenario.agents))
    moved = {i: (x + 0.4, y) if grid.is_free(x + 0.4, y) else (x, y) for i, (x, y) in agents.items()}
    c = config.team.c_range

    field_ms = median_ms(lambda: distance_field(grid, w.goal), args.repeats)
    cold_ms = median_ms(lambda: full_plan(grid, agents, w, c, FieldCache()), args.repeats)
    cache = FieldCache()
    plan_chain(grid, agents, w.base, w.goal, c, cache)
    warm_ms = median_ms(lambda: full_plan(grid, moved, w, c, cache), args.repeats)
    plan = plan_chain(grid, agents, w.base, w.goal, c, FieldCache())
    print(
        f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, python {platform.python_version()}"
    )
    print(
        f"office trial seed {config.seed}: grid {grid.shape[1]} x {grid.shape[0]} cells, "
        f"{len(agents)} agents, {len(plan.goals)} chain goals = fields per cold plan"
    )
    print(f"{'what':34s} {'median ms':>10s} {'p90 ms':>8s}")
    for name, (med, p90) in [
        ("distance field (scikit-fmm)", field_ms),
        ("Alg. 1 plan, cold", cold_ms),
        ("Alg. 1 plan, warm (agents moved)", warm_ms),
    ]:
        print(f"{name:34s} {med:10.1f} {p90:8.1f}")


if __name__ == "__main__":
    main()
