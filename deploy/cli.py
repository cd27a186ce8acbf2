"""The `relink` command line."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from protocol.config import STRATEGIES, RunConfig, TeamConfig

EXIT_USAGE = 2
_OPTIONS = {"n_agents": "--agents", "seed": "--seed", "strategy": "--strategy", "map": "--map"}


class UserError(Exception):
    """A problem with what the user asked for: one line, exit status 2, no traceback."""


def _config(args) -> RunConfig:
    from deploy.inproc import trial_world_defaults

    base, goal = trial_world_defaults(args.map, args.base, args.goal)
    team = TeamConfig() if args.agents is None else TeamConfig(n_agents=args.agents)
    return RunConfig(
        seed=args.seed,
        strategy=getattr(args, "strategy", "full"),
        map=args.map,
        base=base,
        goal=goal,
        team=team,
        cycle_fix=not getattr(args, "no_cycle_fix", False),
    )


def _add_trial_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, default=0, help="trial seed (default 0)")
    p.add_argument("--map", default="office", help="built-in map name, world file or map_server YAML")
    p.add_argument("--agents", type=int, default=None, help="team size (default 7)")
    p.add_argument("--base", type=float, nargs=2, metavar=("X", "Y"), help="base station (m)")
    p.add_argument("--goal", type=float, nargs=2, metavar=("X", "Y"), help="team goal (m)")
    p.add_argument(
        "--no-cycle-fix",
        action="store_true",
        help="pred: let two groups intercept each other forever, as in the paper",
    )


def cmd_run(args) -> int:
    from deploy.inproc import Trace, run_trial
    from deploy.progress import tick_progress

    config = _config(args)
    if not args.inproc:
        print(
            "relink: note: the distributed launcher is not built yet; running the in-process reference",
            file=sys.stderr,
        )
    trace = Trace() if args.out else None
    with tick_progress(enabled=not args.json, total=config.max_ticks, label=f"seed {config.seed}") as prog:
        result = run_trial(config, progress=prog, trace=trace)
    if args.out:
        from deploy.report import write_run

        write_run(Path(args.out), config, result, trace)
    if args.json:
        print(json.dumps(result.model_dump(), sort_keys=False))
    else:
        from deploy.report import summary_text

        print(summary_text(result))
        if args.out:
            print(f"wrote {args.out}/result.json, trace.npz, scenario.relink, trial.png")
    return 0


def cmd_scenario_export(args) -> int:
    from deploy.export import export_npz

    config = _config(args)
    export_npz(config, Path(args.out))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


def cmd_plot(args) -> int:
    from deploy.report import plot_run_dir, plot_seed

    if args.run:
        out = plot_run_dir(Path(args.run), Path(args.out) if args.out else None)
    else:
        config = _config(args)
        out = plot_seed(config, Path(args.out or f"trial-{config.strategy}-{config.seed}.png"))
    print(f"wrote {out}", file=sys.stderr)
    return 0


def cmd_bench_paper(args) -> int:
    from deploy.bench import BenchInputError, bench_paper, table_text

    try:
        summary = bench_paper(
            _config(args), args.trials, args.seed, Path(args.out), jobs=args.jobs, strategies=args.strategies
        )
    except BenchInputError as exc:
        raise UserError(str(exc)) from None
    print(table_text(summary))
    print(
        f"wrote {args.out}/results.csv, summary.json, fig4_solvable.png, fig5_unsolvable.png", file=sys.stderr
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="relink", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("run", help="run one trial and print its result")
    _add_trial_args(p)
    p.add_argument(
        "--strategy", choices=STRATEGIES, default="pred", help="full, search or pred (default pred)"
    )
    p.add_argument("--inproc", action="store_true", help="run the in-process reference runner")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--out", metavar="DIR", help="write result, trace, scenario and figure here")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("scenario", help="scenario files")
    ssub = p.add_subparsers(dest="scenario_command", required=True)
    e = ssub.add_parser("export", help="write a trial's prior and true maps, base, goal and team as .npz")
    _add_trial_args(e)
    e.add_argument("--out", required=True, metavar="FILE.npz")
    e.set_defaults(func=cmd_scenario_export)

    p = sub.add_parser("plot", help="draw a trial like the paper's Fig. 3")
    _add_trial_args(p)
    p.add_argument(
        "--strategy", choices=STRATEGIES, default="pred", help="full, search or pred (default pred)"
    )
    p.add_argument("--run", metavar="DIR", help="draw a run written by `relink run --out DIR`")
    p.add_argument("--out", metavar="FILE.png")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("bench", help="benchmarks")
    bsub = p.add_subparsers(dest="bench_command", required=True)
    b = bsub.add_parser(
        "paper", help="the paper's Sect. 5: every seed with every strategy, CSV, summary, Fig. 4-5"
    )
    _add_trial_args(b)
    b.add_argument("--trials", type=int, default=100, help="number of seeds, from --seed on (default 100)")
    b.add_argument(
        "--strategies", default=",".join(STRATEGIES), help="comma-separated (default full,search,pred)"
    )
    b.add_argument("--jobs", type=int, default=None, help="worker processes (default: CPU count)")
    b.add_argument(
        "--out", required=True, metavar="DIR", help="results.csv, summary.json and figures go here"
    )
    b.set_defaults(func=cmd_bench_paper)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from pydantic import ValidationError

    from deploy.errors import USER_ERRORS

    try:
        return args.func(args)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = str(err.get("loc", ("?",))[-1])
        where = _OPTIONS.get(field, field)
        print(f"relink: error: {where} {err.get('input')!r}: {err.get('msg')}", file=sys.stderr)
    except (UserError, *USER_ERRORS) as exc:
        print(f"relink: error: {exc}", file=sys.stderr)
    except NotImplementedError as exc:
        print(f"relink: error: {exc}", file=sys.stderr)
    except KeyboardInterrupt:
        print("relink: interrupted", file=sys.stderr)
        return 130
    return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
