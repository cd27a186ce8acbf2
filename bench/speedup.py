"""The CPU time of some bench trials on this checkout against another revision, and whether the
two give the same results: how an exact speed-up is measured on a VM whose speed drifts by the
hour (the wall time of one run against another, an hour apart, says more about the hour).

    python bench/speedup.py --base REV [--runs 65:pred 3:search 89:pred] [--pairs 3]

The revision is checked out in a temporary git worktree. Each pair runs the trials once on
either side, in a fresh process, the side that goes first alternating from pair to pair; a
trial is timed by the process's CPU time (`time.process_time`), as the bench's workers run it
(`deploy.bench.run_one`, so REV must have it). Prints the CPU seconds of
each pair and the mean ratio; exit status 1 when any trial's result differs between the sides
in a field other than `wall_s`.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent

CHILD = """
import json, sys, time
from deploy import bench
from deploy.cli import _config, build_parser
from protocol.config import RunConfig
dump = _config(build_parser().parse_args(["bench", "paper", "--out", "unused"])).model_dump()
out = []
for run in sys.argv[1:]:
    seed, strategy = run.split(":")
    config = RunConfig(**{**dump, "seed": int(seed), "strategy": strategy})
    start = time.process_time()
    status, row, why = bench.run_one(config)
    cpu = time.process_time() - start
    row = dict(row or {}, outcome=status, why=why)
    row.pop("wall_s", None)
    out.append({"run": run, "cpu_s": cpu, "row": row})
print(json.dumps(out))
"""


def side(root: Path, runs: list[str]) -> list[dict]:
    env = {**os.environ, "PYTHONPATH": str(root)}
    done = subprocess.run(
        [sys.executable, "-c", CHILD, *runs], cwd=root, env=env, capture_output=True, text=True, timeout=3600
    )
    if done.returncode != 0:
        tail = done.stderr.strip().splitlines()[-1:] or ["(no output)"]
        raise SystemExit(f"the trials failed in {root}: {tail[0]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--base", required=True, help="the git revision to measure against")
    p.add_argument("--runs", nargs="+", default=["65:pred", "3:search", "89:pred"], metavar="SEED:STRATEGY")
    p.add_argument("--pairs", type=int, default=3, help="runs of each side, interleaved (default 3)")
    args = p.parse_args()
    for run in args.runs:
        seed, _, strategy = run.partition(":")
        if not seed.isdigit() or strategy not in ("full", "search", "pred"):
            p.error(f"--runs: {run!r} is not SEED:STRATEGY (strategy full, search or pred)")
    if args.pairs < 1:
        p.error("--pairs: at least 1")
    with tempfile.TemporaryDirectory(prefix="relink-speedup-") as tmp:
        base = Path(tmp) / "base"
        added = subprocess.run(
            ["git", "-C", str(HERE), "worktree", "add", "--detach", str(base), args.base],
            capture_output=True,
            text=True,
        )
        if added.returncode != 0:
            why = (added.stderr.strip().splitlines() or ["git worktree failed"])[-1]
            raise SystemExit(f"--base {args.base}: {why}")
        try:
            return compare(base, args.runs, args.pairs, args.base)
        finally:
            subprocess.run(["git", "-C", str(HERE), "worktree", "remove", "--force", str(base)], check=False)


def compare(base: Path, runs: list[str], pairs: int, rev: str) -> int:
    print(f"CPU seconds of {' '.join(runs)}: {rev} against this checkout, {pairs} pairs", flush=True)
    ratios, differ = [], set()
    for i in range(pairs):
        order = [("base", base), ("here", HERE)]
        got = dict((name, side(root, runs)) for name, root in (order if i % 2 == 0 else order[::-1]))
        cpu = {name: sum(r["cpu_s"] for r in res) for name, res in got.items()}
        for a, b in zip(got["base"], got["here"], strict=True):
            if a["row"] != b["row"]:
                differ.add(a["run"])
        ratios.append(cpu["here"] / cpu["base"])
        both = zip(got["base"], got["here"], strict=True)
        each = "  ".join(f"{a['run']} {a['cpu_s']:.2f}/{b['cpu_s']:.2f}" for a, b in both)
        print(f"pair {i + 1}: {rev} {cpu['base']:.2f} s, here {cpu['here']:.2f} s  ({each})", flush=True)
    mean = statistics.fmean(ratios)
    spread = f" (pairs {min(ratios):.3f}-{max(ratios):.3f})" if len(ratios) > 1 else ""
    print(f"here / {rev}: {mean:.3f} of the CPU time{spread}")
    if differ:
        print(f"results differ (fields other than wall_s) in: {' '.join(sorted(differ))}")
        return 1
    print("results: the same in every field but wall_s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
