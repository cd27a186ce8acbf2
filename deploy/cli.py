"""The `relink` command line."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from protocol.config import (
    DEFAULT_FIELDS,
    FIELD_BACKENDS,
    STRATEGIES,
    RadioConfig,
    RunConfig,
    TeamConfig,
    TrialConfig,
)
from protocol.transport.session import DEFAULT_ENDPOINT

EXIT_USAGE = 2
_OPTIONS = {
    "n_agents": "--agents",
    "seed": "--seed",
    "strategy": "--strategy",
    "map": "--map",
    "time_limit": "--time-limit",
    "loss": "--loss",
    "latency": "--latency",
    "bandwidth": "--bandwidth",
}


class UserError(Exception):
    """A problem with what the user asked for: one line, exit status 2, no traceback."""


def _add_hang_arg(p) -> None:
    p.add_argument(
        "--hang",
        type=float,
        default=2.0,
        metavar="S",
        help="seconds without an agent's heartbeat before the world takes it for hung and goes on "
        "without it (default 2; raise it for dozens of agents on a few cores)",
    )


def _add_fields_arg(p) -> None:
    p.add_argument(
        "--fields",
        choices=FIELD_BACKENDS,
        default=DEFAULT_FIELDS,
        help="the robots' distance-field engine: skfmm (scikit-fmm, the reference) or fast "
        f"(compiled, GIL-free); the trial is made on skfmm either way (default {DEFAULT_FIELDS})",
    )


def _hang(s: float) -> float:
    if not s > 0:  # also NaN
        raise UserError(f"--hang {s}: give a positive number of seconds")
    return s


def _config(args) -> RunConfig:
    from deploy.inproc import trial_world_defaults

    base, goal, drawn_for = trial_world_defaults(args.map, args.base, args.goal)
    agents = args.agents if args.agents is not None else drawn_for
    team = TeamConfig() if agents is None else TeamConfig(n_agents=agents)
    config = RunConfig(
        seed=args.seed,
        strategy=getattr(args, "strategy", "full"),
        map=args.map,
        base=base,
        goal=goal,
        team=team,
        trial=TrialConfig(profile=getattr(args, "profile", "default")),
        cycle_fix=not getattr(args, "no_cycle_fix", False),
        fields=getattr(args, "fields", DEFAULT_FIELDS),
        radio=RadioConfig(
            loss=getattr(args, "loss", 0.0),
            latency=getattr(args, "latency", 0),
            bandwidth=getattr(args, "bandwidth", None),
        ),
        **({"time_limit": args.time_limit} if getattr(args, "time_limit", None) else {}),
    )
    _note_doors(config)
    return config


def _note_doors(config: RunConfig) -> None:
    """A map with fewer doors than a trial changes (a map_server map has none) makes trials of
    the doors it has: said once, so that nobody takes them for the paper's."""
    from deploy.inproc import trial_world
    from deploy.trials import door_changes

    closures, openings = door_changes(trial_world(config), config)
    t = config.trial
    if (closures, openings) != (t.closures, t.openings):
        print(
            f"relink: note: map {config.map} has doors for {closures} of a trial's {t.closures} closures "
            f"and {openings} of its {t.openings} openings: its trials make those and drop "
            f"{t.obstacles} obstacles",
            file=sys.stderr,
        )


def _add_point_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--base", type=float, nargs=2, metavar=("X", "Y"), help="base station (m)")
    p.add_argument("--goal", type=float, nargs=2, metavar=("X", "Y"), help="team goal (m)")


def _add_foxglove_arg(p: argparse.ArgumentParser, more: str = "") -> None:
    p.add_argument(
        "--foxglove",
        nargs="?",
        const="127.0.0.1:8765",
        metavar="HOST:PORT",
        help=f"serve the live scene to the Foxglove app (default 127.0.0.1:8765; docs/foxglove.md){more}",
    )


def _foxglove(args) -> tuple[str, int] | None:
    from deploy.foxglove_live import parse_address

    return None if args.foxglove is None else parse_address(args.foxglove)


def _add_trial_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, default=0, help="trial seed (default 0)")
    p.add_argument("--map", default="office", help="built-in map name, world file or map_server YAML")
    p.add_argument("--agents", type=int, default=None, help="team size (default: the map's team, else 7)")
    _add_point_args(p)
    p.add_argument("--time-limit", type=float, metavar="S", help="end the trial as a timeout after S s (600)")
    p.add_argument(
        "--profile",
        choices=("default", "paper"),
        default="default",
        help="trials: changes anywhere (default), or on the routes a chain takes (paper: as hard as its)",
    )
    p.add_argument(
        "--no-cycle-fix",
        action="store_true",
        help="pred: turn the cycle fix off (one group keeps its chain once a cycle is seen)",
    )


def cmd_run(args) -> int:
    from deploy.inproc import Trace
    from deploy.progress import tick_progress

    config = _config(args)
    hang_s = _hang(args.hang)
    trace = Trace() if args.out else None
    if args.inproc and (args.foxglove or args.record):
        raise UserError("run --inproc has no bus to watch: drop --foxglove and --record, or --inproc")
    with tick_progress(enabled=not args.json, total=config.max_ticks, label=f"seed {config.seed}") as prog:
        if args.inproc:
            from deploy.inproc import run_trial

            result = run_trial(config, progress=prog, trace=trace)
        else:
            from deploy.launcher import LaunchError, LaunchOptions, launch

            options = LaunchOptions(
                listen=args.listen,
                connect=args.connect,
                out=Path(args.out) / "logs" if args.out else None,
                timeline=_timeline(args.faults),
                hang_s=hang_s,
                realtime=args.realtime,
                run=args.run,
                record=Path(args.record) if args.record else None,
                secure=not args.insecure,
                secrets=Path(args.secrets) if args.secrets else None,
                tls=_run_tls(args),
                foxglove=_foxglove(args),
            )
            try:
                result = launch(config, options, progress=prog, trace=trace)
            except LaunchError as exc:
                raise UserError(str(exc)) from None
    if args.out:
        from deploy.report import write_run

        write_run(Path(args.out), config, result, trace)
    if args.json:
        print(json.dumps(result.as_json(), sort_keys=False))
    else:
        from deploy.report import summary_text

        print(summary_text(result))
        if args.out:
            print(f"wrote {args.out}/result.json, trace.npz, scenario.relink, trial.png")
    return 0


def _run_tls(args):
    from protocol.transport.security import Tls

    if not (args.tls_cert or args.tls_key or args.tls_ca):
        return None
    if not (args.tls_cert and args.tls_key and args.tls_ca):
        raise UserError("TLS: give --tls-cert, --tls-key and --tls-ca together")
    return Tls(ca=args.tls_ca, cert=args.tls_cert, key=args.tls_key)


def _timeline(path: str | None):
    if not path:
        return ()
    from deploy.faults import load_timeline

    return load_timeline(path)


LOG_LEVEL_ENV = "RELINK_LOG_LEVEL"  # how `--log-level` reaches the processes a run starts
LOG_LEVELS = ("debug", "info", "warning", "error")


def _processes_log() -> None:
    import logging

    level = os.environ.get(LOG_LEVEL_ENV, "info").upper()
    logging.basicConfig(level=level, format="%(asctime)s %(name)s %(levelname)s: %(message)s")


def _add_common_args(parser: argparse.ArgumentParser) -> None:
    """--zenoh-config and --log-level on every command, sub-command and node."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in dict.fromkeys(action.choices.values()):
                _add_common_args(child)
    if any("--zenoh-config" in a.option_strings for a in parser._actions):
        return
    parser.add_argument(
        "--zenoh-config",
        metavar="FILE.json5",
        help="the site's Zenoh configuration (as ZENOH_CONFIG); relink keeps its mode, endpoints, "
        "authentication, access control and scouting off over it",
    )
    parser.add_argument(
        "--log-level", choices=LOG_LEVELS, help="relink's log (default info; Zenoh's own: RUST_LOG)"
    )


def _common_env(args) -> None:
    """What --zenoh-config and --log-level say, put where this process and the ones it starts
    read it; a configuration that Zenoh cannot read is refused before anything starts."""
    from protocol.transport.session import ZENOH_CONFIG_ENV, site_config

    if getattr(args, "zenoh_config", None):
        os.environ[ZENOH_CONFIG_ENV] = args.zenoh_config
    if getattr(args, "log_level", None):
        os.environ[LOG_LEVEL_ENV] = args.log_level
    if os.environ.get(ZENOH_CONFIG_ENV):
        site_config()


def _connect(args) -> tuple[str, ...]:
    return tuple(args.connect or [DEFAULT_ENDPOINT])


def _bus(args):
    from protocol.transport.bus import BusOptions

    return BusOptions(run=args.run, connect=_connect(args), credentials=_credentials(args), tls=_tls(args))


def _tls(args):
    from protocol.transport.security import Tls

    return Tls(ca=args.tls_ca) if getattr(args, "tls_ca", None) else None


def _credentials(args):
    from protocol.transport.security import Credentials

    return Credentials.load(args.credentials) if args.credentials else None


def cmd_secrets(args) -> int:
    from protocol.transport.security import write_secrets

    n = args.agents if args.agents is not None else RunConfig().team.n_agents
    try:
        out = write_secrets(Path(args.dir), args.run, n)
    except OSError as exc:
        raise UserError(f"{args.dir}: cannot write credentials ({exc.strerror})") from None
    print(f"wrote credentials for run {args.run!r} ({n} agents) to {out}: <role>.cred, {n + 5} roles")
    return 0


def cmd_router(args) -> int:
    from deploy.router import run_router
    from protocol.transport.security import Tls

    tls = Tls(cert=args.tls_cert, key=args.tls_key, ca=args.tls_ca) if args.tls_cert or args.tls_key else None
    return run_router(
        args.listen, users_file=args.users, acl_file=args.acl, tls=tls,
        connect=args.connect or (), credentials=_credentials(args),
    )  # fmt: skip


def _config_file(path: str) -> RunConfig:
    """A run configuration file (JSON, as the launcher writes it), or one line naming the problem."""
    from pydantic import ValidationError

    try:
        return RunConfig.model_validate_json(Path(path).read_text())
    except OSError as exc:
        raise UserError(f"{path}: cannot read ({exc.strerror})") from None
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(p) for p in err.get("loc", ())) or "(top level)"
        raise UserError(f"{path}: {where}: {err.get('msg')}") from None


def cmd_world(args) -> int:
    from world_sim.node import WorldNode, WorldOptions
    from world_sim.scenario import Scenario

    _processes_log()
    if args.config:
        config = _config_file(args.config)
    else:
        config = _config(args)
    if args.scenario:
        scenario = Scenario.load(args.scenario)
    else:
        from deploy.inproc import trial_world
        from deploy.trials import generate

        scenario = generate(trial_world(config), config)
    options = WorldOptions(
        bus=_bus(args),
        deadline_s=args.deadline,
        hang_s=_hang(args.hang),
        startup_s=args.startup,
        realtime=args.realtime,
    )
    result = WorldNode(scenario, config, options).run()
    print(json.dumps(result.as_json()))
    return 0


def cmd_radio(args) -> int:
    from radio.model import RadioSettings
    from radio.node import RadioOptions, run_radio

    _processes_log()
    try:
        settings = RadioSettings(loss=args.loss, latency=args.latency, bandwidth=args.bandwidth)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    options = RadioOptions(bus=_bus(args), seed=args.seed, settings=settings)
    return run_radio(options)


def cmd_agent(args) -> int:
    from agent.node import NodeOptions, run_node

    _processes_log()
    options = NodeOptions(bus=_bus(args), rejoin=args.rejoin)
    return run_node(args.id, options)


def cmd_base(args) -> int:
    from agent.node import NodeOptions, run_node
    from protocol.comms import BASE

    _processes_log()
    options = NodeOptions(bus=_bus(args))
    return run_node(BASE, options)


def _add_node_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--connect", action="append", default=None, metavar="ENDPOINT", help="router endpoint(s)")
    p.add_argument("--run", default="default", help="run id the keys are scoped by (default 'default')")
    p.add_argument("--credentials", metavar="FILE", help="USER:PASSWORD for a router that authenticates")
    p.add_argument("--tls-ca", metavar="FILE.pem", help="CA of the router's TLS certificate (tls/ endpoints)")


def _add_tls_server_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--tls-cert", metavar="FILE.pem", help="the router's TLS certificate (a tls/ endpoint)")
    p.add_argument("--tls-key", metavar="FILE.pem", help="the private key of that certificate")


def _add_radio_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--loss", type=float, default=0.0, help="probability a receiver misses a frame")
    p.add_argument("--latency", type=int, default=0, help="extra ticks a frame spends in the air")
    p.add_argument("--bandwidth", type=int, default=None, help="payload bytes per sender and tick")


INJECT_FORMS = [
    ("door-close", [("door", str)], "close a door (its name in the world file)"),
    ("door-open", [("door", str)], "open a door"),
    ("obstacle", [("x", float), ("y", float), ("w", float), ("h", float)], "drop an obstacle (m)"),
    ("link-loss", [("p", float)], "every link loses frames with probability P"),
    ("jam", [("x", float), ("y", float), ("r", float)], "jam the radio within R m of (X, Y)"),
    ("partition", [("sides", str)], "split the radio, e.g. 0,1,2/3,4,-1 (-1 = base)"),
    ("radio-off", [("agent", int)], "switch one node's radio off"),
    ("radio-on", [("agent", int)], "switch it back on"),
    ("radio-clear", [], "lift every radio fault"),
    ("agent-kill", [("agent", int)], "the agent's process dies (SIGKILL)"),
    ("router-restart", [], "the run's router dies (SIGKILL); its launcher restarts it"),
    ("agent-freeze", [("agent", int), ("seconds", float)], "the agent's process stops answering"),
]


def _fault_of(args):
    from deploy.inject import parse_sides
    from protocol.messages import Fault

    kind = args.fault
    fields = {
        "door-close": lambda: {"door": args.door},
        "door-open": lambda: {"door": args.door},
        "obstacle": lambda: {"rect": (args.x, args.y, args.w, args.h)},
        "link-loss": lambda: {"p": args.p},
        "jam": lambda: {"zone": (args.x, args.y, args.r)},
        "partition": lambda: {"sides": parse_sides(args.sides)},
        "agent-freeze": lambda: {"agent": args.agent, "seconds": args.seconds},
    }.get(kind, lambda: {"agent": args.agent} if hasattr(args, "agent") else {})()
    return Fault(kind=kind, **fields)


def cmd_inject(args) -> int:
    from deploy.inject import InjectError, inject

    fault = _fault_of(args)
    try:
        inject(_connect(args), args.run, [fault], credentials=_credentials(args), tls=_tls(args))
    except InjectError as exc:
        raise UserError(str(exc)) from None
    print(f"injected {fault.kind} into run {args.run!r}", file=sys.stderr)
    return 0


def cmd_faults_run(args) -> int:
    from deploy.faults import load_timeline
    from deploy.inject import InjectError, run_timeline

    timeline = load_timeline(args.timeline)
    try:
        sent = run_timeline(
            _connect(args), args.run, timeline, credentials=_credentials(args), tls=_tls(args)
        )
    except InjectError as exc:
        raise UserError(str(exc)) from None
    print(f"sent {sent} of {len(timeline)} faults", file=sys.stderr)
    return 0 if sent == len(timeline) else 1


def cmd_monitor(args) -> int:
    from deploy.monitor import run_monitor

    record = Path(args.record) if args.record else None
    return run_monitor(
        _connect(args),
        args.run,
        record=record,
        plain=args.plain,
        duration=args.duration,
        credentials=_credentials(args),
        tls=_tls(args),
        foxglove=_foxglove(args),
    )


def cmd_ros2_bridge(args) -> int:
    from deploy.ros2.bridge import run_bridge

    if args.domain is not None and args.domain < 0:
        raise UserError(f"--domain {args.domain}: a ROS domain id is 0 or more")
    try:
        return run_bridge(
            _connect(args), args.run, domain=args.domain, duration=args.duration,
            credentials=_credentials(args), tls=_tls(args),
        )  # fmt: skip
    except ValueError as exc:  # ROS_DOMAIN_ID that is not a number
        raise UserError(str(exc)) from None


def cmd_export(args) -> int:
    from deploy.ros2.bag import export_rosbag2

    counts = export_rosbag2(args.from_, args.rosbag2)
    print(f"wrote {args.rosbag2}: {sum(counts.values())} messages on {len(counts)} topics", file=sys.stderr)
    return 0


def cmd_maps(args) -> int:
    from world_sim.maps import BUILTIN_MAPS, SUITE, description, load_map
    from world_sim.mapserver import FOUND
    from world_sim.worldfile import door_lines

    names = args.maps or BUILTIN_MAPS
    if args.plot and len(names) != 1:
        raise UserError("maps --plot: name one map")
    for name in names:
        w = load_map(name, args.base, args.goal)
        grid, shut = w.prior, sum(not d.open for d in w.doors)
        tag = " (suite)" if name in SUITE else ""
        print(f"{w.name}{tag}: {description(name) or name}")
        size = f"{grid.width:g} m x {grid.height:g} m at {grid.resolution:g} m"
        doors = f"{len(w.doors)} doors ({len(w.doors) - shut} open, {shut} closed)"
        found = sum(d.name.startswith(FOUND) for d in w.doors)
        if found:
            doors += f", {found} of them found in the image"
        print(f"  {size}, base {w.base}, goal {w.goal}, {doors}")
        if args.doors:
            print("doors:")
            print("\n".join(door_lines(w.doors)))
        if args.plot:
            from deploy.report import draw_map

            print(f"wrote {draw_map(w, Path(args.plot))}", file=sys.stderr)
    return 0


def cmd_scenario_export(args) -> int:
    from deploy.export import export_map_server, export_npz
    from deploy.inproc import trial_world
    from deploy.trials import generate

    if not args.out and not args.map_server:
        raise UserError("scenario export: give --out FILE.npz, --map-server DIR or both")
    config = _config(args)
    scenario = generate(trial_world(config), config)
    if args.out:
        export_npz(config, Path(args.out), scenario)
        print(f"wrote {args.out}", file=sys.stderr)
    if args.map_server:
        written = export_map_server(config, Path(args.map_server), scenario)
        print(f"wrote {', '.join(str(p) for p in written)} (and their .pgm)", file=sys.stderr)
    return 0


def cmd_plot(args) -> int:
    from deploy.report import plot_run_dir, plot_seed

    if args.foxglove_layout:
        from deploy.foxglove_layout import draw_layout

        if not args.from_:
            raise UserError("plot --foxglove-layout: give the recording with --from FILE.mcap")
        out = draw_layout(Path(args.from_), Path(args.foxglove_layout))
    elif args.from_:
        from deploy.recording import plot_recording

        out = plot_recording(Path(args.from_), Path(args.out) if args.out else None)
    elif args.run:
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


def cmd_bench_maps(args) -> int:
    from deploy.bench import BenchInputError, bench_maps, maps_table_text, table_text
    from world_sim.maps import SUITE

    maps = args.maps or list(SUITE)
    if (args.base or args.goal) and len(maps) > 1:
        raise UserError("--base and --goal are one map's points: give one map with --maps, or none")
    configs = {m: _config(argparse.Namespace(**{**vars(args), "map": m})) for m in maps}
    try:
        suite = bench_maps(
            configs, args.trials, args.seed, Path(args.out), jobs=args.jobs, strategies=args.strategies,
            note=lambda msg: print(f"relink bench maps: {msg}", file=sys.stderr, flush=True),
        )  # fmt: skip
    except BenchInputError as exc:
        raise UserError(str(exc)) from None
    for name, summary in suite["per_map"].items():
        print(f"== {name}\n{table_text(summary)}\n")
    print(f"== across maps (the suite: every map's trials pooled)\n{maps_table_text(suite)}")
    print(
        f"wrote {args.out}/MAP/ (as bench paper) for {', '.join(maps)}; {args.out}/summary.json",
        file=sys.stderr,
    )
    return 0


def cmd_bench_perf(args) -> int:
    import json

    from deploy.perf import perf, table_text

    if args.repeats < 1:
        raise UserError(f"--repeats {args.repeats}: give at least 1")
    if args.time_limit <= 0:
        raise UserError(f"--time-limit {args.time_limit}: give a positive number of seconds")
    result = perf(
        args.repeats,
        tuple(args.seeds),
        args.time_limit,
        distributed_run=not args.no_distributed,
        progress=lambda msg: print(f"relink bench perf: {msg}", file=sys.stderr, flush=True),
        fields=args.fields,
    )
    print(json.dumps(result, indent=2) if args.json else table_text(result))
    return 0


def cmd_bench_scale(args) -> int:
    from deploy.scale import MAPS, bench_scale, table_text
    from world_sim.maps import BUILTIN_MAPS

    for m in args.maps:
        if m not in BUILTIN_MAPS:
            raise UserError(
                f"--maps {m}: not a built-in map ({', '.join(BUILTIN_MAPS)}); "
                f"the study uses {', '.join(MAPS)}"
            )
    if any(n < 2 for n in args.agents):
        raise UserError(f"--agents {' '.join(map(str, args.agents))}: a chain needs at least 2 agents")
    if args.time_limit is not None and args.time_limit <= 0:
        raise UserError(f"--time-limit {args.time_limit}: give a positive number of seconds")
    out = Path(args.out)
    rows = bench_scale(
        out, args.maps, args.agents, args.seed, args.time_limit, distributed=not args.no_distributed,
        fields=args.fields,
        say=lambda msg: print(f"relink bench scale: {msg}", file=sys.stderr, flush=True),
    )  # fmt: skip
    print(table_text(rows))
    print(f"wrote {out}/scale.csv, scale.png", file=sys.stderr)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="relink", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("run", help="run one trial and print its result")
    _add_trial_args(p)
    p.add_argument(
        "--strategy", choices=STRATEGIES, default="pred", help="full, search or pred (default pred)"
    )
    _add_fields_arg(p)
    p.add_argument("--inproc", action="store_true", help="run the in-process reference runner")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--out", metavar="DIR", help="write result, scenario, figure (and process logs) here")
    p.add_argument("--listen", default=DEFAULT_ENDPOINT, help=f"router endpoint (default {DEFAULT_ENDPOINT})")
    p.add_argument(
        "--connect",
        metavar="ENDPOINT",
        help="join the router already there (yours, or a site's) instead of starting one; "
        "with --secrets DIR for a secured one, --insecure for an open one",
    )
    p.add_argument("--faults", metavar="TIMELINE.yaml", help="run this fault timeline during the trial")
    p.add_argument("--record", metavar="FILE.mcap", help="record every message on the bus (MCAP)")
    _add_foxglove_arg(p, " (with --realtime 1 to watch it at its own pace)")
    p.add_argument("--run", default="default", help="run id the keys are scoped by (default 'default')")
    p.add_argument(
        "--insecure", action="store_true", help="no authentication or access control on the bus (demos)"
    )
    p.add_argument(
        "--secrets", metavar="DIR", help="keep the credentials here; reuse those `relink secrets` made"
    )
    _add_tls_server_args(p)
    p.add_argument("--tls-ca", metavar="FILE.pem", help="the CA that signed --tls-cert (for the clients)")
    _add_radio_args(p)
    p.add_argument("--realtime", type=float, metavar="FACTOR", help="tick on the wall clock at FACTOR")
    _add_hang_arg(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("secrets", help="make a run's credentials ahead of `relink run --secrets DIR`")
    p.add_argument("dir", metavar="DIR", help="directory (made private to its owner)")
    p.add_argument("--agents", type=int, default=None, help="team size (default: the map's team, else 7)")
    p.add_argument("--run", default="default", help="run id (default 'default')")
    p.set_defaults(func=cmd_secrets)

    p = sub.add_parser("router", help="the Zenoh router the processes of a run connect to")
    p.add_argument("--listen", default=DEFAULT_ENDPOINT, help=f"endpoint (default {DEFAULT_ENDPOINT})")
    p.add_argument("--users", metavar="FILE", help="USER:PASSWORD lines: authenticate every session")
    p.add_argument("--acl", metavar="FILE.json", help="Zenoh access_control block to enforce")
    p.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help="another router to link with (a run across hosts: one router a host)")  # fmt: skip
    p.add_argument("--credentials", metavar="FILE", help="its USER:PASSWORD for the router it links with")
    p.add_argument("--tls-ca", metavar="FILE.pem", help="CA of the other router's TLS certificate")
    _add_tls_server_args(p)
    p.set_defaults(func=cmd_router)

    p = sub.add_parser("world", help="the world simulator process: ground truth and clock")
    _add_trial_args(p)
    p.add_argument("--strategy", choices=STRATEGIES, default="pred")
    _add_fields_arg(p)
    p.add_argument("--scenario", metavar="FILE", help="scenario file (default: generate from --seed)")
    p.add_argument("--config", metavar="FILE.json", help="run configuration written by the launcher")
    p.add_argument("--deadline", type=float, default=10.0, help="seconds a tick waits for commands")
    p.add_argument("--startup", type=float, default=90.0, help="seconds to wait for every process")
    p.add_argument("--realtime", type=float, metavar="FACTOR", help="tick on the wall clock")
    _add_hang_arg(p)
    _add_node_args(p)
    p.set_defaults(func=cmd_world)

    p = sub.add_parser("radio", help="the radio emulator process")
    p.add_argument("--seed", type=int, default=0, help="seed of the loss process")
    _add_radio_args(p)
    _add_node_args(p)
    p.set_defaults(func=cmd_radio)

    p = sub.add_parser("agent", help="one agent (robot) process")
    p.add_argument("--id", type=int, required=True, help="agent id, 0..N-1")
    p.add_argument(
        "--rejoin",
        action="store_true",
        help="join a running trial (a lost agent restarted): belief from its neighbours",
    )
    _add_node_args(p)
    p.set_defaults(func=cmd_agent)

    p = sub.add_parser("base", help="the base station process")
    _add_node_args(p)
    p.set_defaults(func=cmd_base)

    p = sub.add_parser("monitor", help="attach to a running system and show it live")
    _add_node_args(p)
    p.add_argument("--record", metavar="FILE.mcap", help="record every message on the bus (MCAP)")
    p.add_argument("--plain", action="store_true", help="one line per tick instead of the live view")
    p.add_argument("--duration", type=float, metavar="S", help="detach after S seconds")
    _add_foxglove_arg(p)
    p.set_defaults(func=cmd_monitor)

    p = sub.add_parser("ros2-bridge", help="publish a running trial to ROS 2 over rmw_zenoh (no ROS needed)")
    _add_node_args(p)
    p.add_argument("--domain", type=int, metavar="N", help="ROS domain id (default ROS_DOMAIN_ID, else 0)")
    p.add_argument("--duration", type=float, metavar="S", help="detach after S seconds")
    p.set_defaults(func=cmd_ros2_bridge)

    p = sub.add_parser("export", help="a recording in another format")
    p.add_argument("--from", dest="from_", required=True, metavar="FILE.mcap", help="a `--record` recording")
    p.add_argument("--rosbag2", required=True, metavar="DIR", help="a new rosbag2 (MCAP) of the ROS 2 topics")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("inject", help="inject a fault into a running system")
    _add_node_args(p)
    isub = p.add_subparsers(dest="fault", required=True)
    for kind, metavars, helptext in INJECT_FORMS:
        f = isub.add_parser(kind, help=helptext)
        for name, typ in metavars:
            f.add_argument(name, type=typ)
    p.set_defaults(func=cmd_inject)

    p = sub.add_parser("faults", help="fault timelines")
    fsub = p.add_subparsers(dest="faults_command", required=True)
    f = fsub.add_parser("run", help="send a timeline's faults to a running system at their times")
    f.add_argument("timeline", metavar="TIMELINE.yaml")
    _add_node_args(f)
    f.set_defaults(func=cmd_faults_run)

    p = sub.add_parser("maps", help="the built-in maps (the suite a study runs on), or what a map file holds")
    p.add_argument(
        "maps", nargs="*", metavar="MAP", help="built-in names or map files (default: every built-in)"
    )
    p.add_argument(
        "--doors", action="store_true", help="list the doors, as a world file or a sidecar declares them"
    )
    p.add_argument("--plot", metavar="FILE.png", help="draw the map, its doors, base and goal")
    _add_point_args(p)
    p.set_defaults(func=cmd_maps)

    p = sub.add_parser("scenario", help="scenario files")
    ssub = p.add_subparsers(dest="scenario_command", required=True)
    e = ssub.add_parser(
        "export",
        help="write a trial's prior and true maps, base, goal and team as .npz, or as map_server maps",
    )
    _add_trial_args(e)
    e.add_argument("--out", metavar="FILE.npz", help="prior and true grids, base, goal, team, ranges")
    e.add_argument(
        "--map-server", metavar="DIR", help="prior.yaml and truth.yaml with their PGM (ROS map_server)"
    )
    e.set_defaults(func=cmd_scenario_export)

    p = sub.add_parser("plot", help="draw a trial like the paper's Fig. 3")
    _add_trial_args(p)
    p.add_argument(
        "--strategy", choices=STRATEGIES, default="pred", help="full, search or pred (default pred)"
    )
    _add_fields_arg(p)
    p.add_argument("--run", metavar="DIR", help="draw a run written by `relink run --out DIR`")
    p.add_argument("--from", dest="from_", metavar="FILE.mcap", help="draw a trial from a recording")
    p.add_argument("--out", metavar="FILE.png")
    p.add_argument(
        "--foxglove-layout",
        metavar="FILE.png",
        help="with --from: draw the recording's Foxglove scene and log",
    )
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("bench", help="benchmarks")
    bsub = p.add_subparsers(dest="bench_command", required=True)
    b = bsub.add_parser(
        "paper", help="the paper's Sect. 5: every seed with every strategy, CSV, summary, Fig. 4-5"
    )
    _add_trial_args(b)
    _add_fields_arg(b)
    b.add_argument("--trials", type=int, default=100, help="number of seeds, from --seed on (default 100)")
    b.add_argument(
        "--strategies", default=",".join(STRATEGIES), help="comma-separated (default full,search,pred)"
    )
    b.add_argument("--jobs", type=int, default=None, help="worker processes (default: CPU count)")
    b.add_argument(
        "--out", required=True, metavar="DIR", help="results.csv, summary.json and figures go here"
    )
    b.set_defaults(func=cmd_bench_paper)
    b = bsub.add_parser(
        "maps", help="the paper's study on every map of the suite: a table per map and across maps"
    )
    _add_trial_args(b)
    _add_fields_arg(b)
    b.add_argument(
        "--maps", nargs="+", metavar="MAP", help="maps (built-in names or files; default: the suite)"
    )
    b.add_argument("--trials", type=int, default=50, help="seeds per map, from --seed on (default 50)")
    b.add_argument(
        "--strategies", default=",".join(STRATEGIES), help="comma-separated (default full,search,pred)"
    )
    b.add_argument("--jobs", type=int, default=None, help="worker processes (default: CPU count)")
    b.add_argument("--out", required=True, metavar="DIR", help="a directory per map and summary.json go here")
    b.set_defaults(func=cmd_bench_maps)
    b = bsub.add_parser("perf", help="what it costs here: planning, lidar, ticks/s, radio, bytes, memory")
    b.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    b.add_argument("--repeats", type=int, default=30, help="timings per kernel (default 30)")
    b.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=[8],
        help="pred trials timed inside (default 8; the first also gives the ticks per second)",
    )
    b.add_argument("--time-limit", type=float, default=600.0, help="simulated seconds per trial (600)")
    b.add_argument("--no-distributed", action="store_true", help="skip the distributed run (about a minute)")
    _add_fields_arg(b)
    b.set_defaults(func=cmd_bench_perf)
    b = bsub.add_parser("scale", help="cost against team size (7-50) and map size (200-800 cells a side)")
    b.add_argument("--out", required=True, metavar="DIR", help="scale.csv and scale.png go here")
    b.add_argument("--maps", nargs="+", default=["office", "office-2x2", "office-4x4"], help="built-in maps")
    _add_fields_arg(b)
    b.add_argument("--agents", type=int, nargs="+", default=[7, 15, 30, 50], help="team sizes")
    b.add_argument("--seed", type=int, default=0, help="trial seed (default 0)")
    b.add_argument(
        "--time-limit",
        type=float,
        default=None,
        help="simulated seconds per run (default: 10, 2 for big teams, 0.6 on 800 x 800)",
    )
    b.add_argument(
        "--no-distributed",
        action="store_true",
        help="in process only (default: distributed too, to 400 x 400)",
    )
    b.set_defaults(func=cmd_bench_scale)
    _add_common_args(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from pydantic import ValidationError

    try:
        _common_env(args)
        return args.func(args)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = str(err.get("loc", ("?",))[-1])
        where = _OPTIONS.get(field, field)
        print(f"relink: error: {where} {err.get('input')!r}: {err.get('msg')}", file=sys.stderr)
    except (UserError, NotImplementedError) as exc:
        print(f"relink: error: {exc}", file=sys.stderr)
    except Exception as exc:
        from deploy.errors import USER_ERRORS  # here, not above: it imports every layer's errors

        if not isinstance(exc, USER_ERRORS):
            raise
        print(f"relink: error: {exc}", file=sys.stderr)
    except KeyboardInterrupt:
        print("relink: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (`relink maps | head`): nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
