"""Pred on a lossy radio: success rate and mission time against the frame loss on every link.

    python bench/faults.py [--scenarios 20] [--rates 0 0.1 0.3 0.5] [--strategy pred] [--jobs 2]

Each rate runs the same scenarios: the first N solvable trials from seed 0 (solvable as
`relink bench paper` judges it). In process (the distributed run of a seed gives the same
result: tests/test_distributed.py); every receiver misses each frame with probability P,
drawn from a generator of the trial's seed. Prints one row per rate; `--out FILE.csv` keeps
every trial.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
import time
from pathlib import Path

from deploy.bench import BenchProgress, run_bench
from deploy.inproc import trial_world
from deploy.trials import generate, solvable
from protocol.config import RadioConfig, RunConfig


def solvable_seeds(n: int, base: RunConfig) -> list[int]:
    world, seeds, seed = trial_world(base), [], 0
    while len(seeds) < n:
        config = base.model_copy(update={"seed": seed})
        if solvable(generate(world, config), config):
            seeds.append(seed)
        seed += 1
    return seeds


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=int, default=20)
    ap.add_argument("--rates", type=float, nargs="+", default=[0.0, 0.1, 0.3, 0.5])
    ap.add_argument("--strategy", default="pred", choices=["full", "search", "pred"])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", metavar="FILE.csv")
    args = ap.parse_args()
    seeds = solvable_seeds(args.scenarios, RunConfig())
    print(f"scenarios (solvable seeds): {seeds}", file=sys.stderr)
    head = ("loss", "runs", "success", "mission s", "timeout", "infeasible", "wall s")
    print(f"{args.strategy} on {len(seeds)} solvable scenarios, frame loss on every link")
    print(" ".join(f"{h:>{w}}" for h, w in zip(head, (5, 5, 9, 10, 8, 10, 7), strict=True)), flush=True)
    rows = []
    for rate in args.rates:  # a row as each rate is done: a long run keeps what it measured
        base = RunConfig(radio=RadioConfig(loss=rate))
        t0 = time.perf_counter()
        got, _ = run_bench(base, seeds, [args.strategy], args.jobs, BenchProgress(len(seeds)))
        wall = time.perf_counter() - t0
        ok = [r for r in got if r["status"] == "success"]
        times = [r["mission_time_s"] for r in ok]
        statuses = {s: sum(r["status"] == s for r in got) for s in ("success", "timeout", "infeasible")}
        print(
            f"{rate:>5.0%} {len(got):>5} {100 * len(ok) / len(got):>8.0f}% "
            f"{(statistics.mean(times) if times else float('nan')):>10.1f} "
            f"{statuses['timeout']:>8} {statuses['infeasible']:>10} {wall:>7.0f}",
            flush=True,
        )
        rows += [{"loss": rate, **r} for r in got]
    if args.out:
        with open(Path(args.out), "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
