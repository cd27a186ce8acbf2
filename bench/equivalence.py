"""The distributed run against the in-process reference, as a user runs both.

    python bench/equivalence.py [--seeds 0 1 2 3 4] [--strategies full search pred]

For every seed and strategy, `relink run --json` (router, world, radio, base and every agent
in its own OS process, on a loopback port of its own) and `relink run --inproc --json`; prints
one row each: whether the two results agree in every field but `wall_s`, and if not, which
fields differ. Exit status 1 when any pair differs.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

from protocol.transport.session import free_loopback_endpoint as free_endpoint


def run(*args: str) -> tuple[dict, float]:
    start = time.perf_counter()
    done = subprocess.run(["relink", "run", "--json", *args], capture_output=True, text=True, timeout=1800)
    if done.returncode != 0:
        raise SystemExit(f"relink run {' '.join(args)} failed: {done.stderr.strip().splitlines()[-1:]}")
    result = json.loads(done.stdout)
    result.pop("wall_s", None)
    return result, time.perf_counter() - start


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--strategies", nargs="+", default=["full", "search", "pred"])
    args = ap.parse_args()
    print("| seed | strategy | status | identical | distributed wall | in-process wall |")
    print("|---|---|---|---|---|---|")
    differ = 0
    for seed in args.seeds:
        for strategy in args.strategies:
            common = ("--seed", str(seed), "--strategy", strategy)
            dist, dist_s = run(*common, "--listen", free_endpoint())
            ref, ref_s = run(*common, "--inproc")
            bad = sorted(k for k in set(dist) | set(ref) if dist.get(k) != ref.get(k))
            differ += bool(bad)
            same = "yes" if not bad else "no: " + ", ".join(bad)
            row = (seed, strategy, ref["status"], same, f"{dist_s:.1f} s", f"{ref_s:.1f} s")
            print("| " + " | ".join(map(str, row)) + " |", flush=True)
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
