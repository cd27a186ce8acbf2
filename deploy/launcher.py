"""`relink run`: the whole distributed system for one trial, supervised.

Router, world, radio, base and every agent are separate OS processes, forked by a server
that holds no session and has imported them (deploy.forkserver), or started with `subprocess`
where it cannot; never forked from a process holding a session. The launcher watches them:
the trial's result arrives on `sim/end`; a child that dies first ends the run with a message
naming it and the tail of its log; Ctrl-C ends it too. Nothing is left running afterwards.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from deploy.child_env import child_env
from deploy.faults import due
from deploy.forkserver import ForkedProcess, ForkServer
from deploy.inproc import Trace, trial_world
from deploy.trials import generate, solvable
from protocol.codec import encode
from protocol.comms import BASE
from protocol.config import RunConfig
from protocol.keys import Keys
from protocol.messages import Fault, TrialEnd, WorldState
from protocol.results import TrialResult
from protocol.transport.bus import SUPERVISED_ENV, Bus
from protocol.transport.security import (
    ACL_FILE,
    USERS_FILE,
    Credentials,
    SecurityError,
    Tls,
    agent_user,
    provision,
)
from protocol.transport.session import DEFAULT_ENDPOINT, SessionError, ensure_listenable

if TYPE_CHECKING:
    from deploy.foxglove_live import LiveView


class LaunchError(RuntimeError):
    """The run could not be carried out: one line (with a log tail) for the user."""


@dataclass(frozen=True)
class LaunchOptions:
    listen: str = DEFAULT_ENDPOINT
    connect: str | None = None  # join the router already at this endpoint instead of starting one
    out: Path | None = None  # keep logs (and scenario, config) here; else a temporary directory
    timeline: Sequence[tuple[float, Fault]] = ()
    deadline_s: float = 10.0
    hang_s: float = 2.0  # an agent's heartbeat silent this long: hung (raise it for big teams on few cores)
    realtime: float | None = None
    startup_s: float | None = None  # how long the world waits for every process; None: startup_allowance
    run: str = "default"  # the run id keys are scoped by (one router per run, so no clash)
    record: Path | None = None  # write every sample of the run to this MCAP file
    secure: bool = True  # authenticate every process and enforce the per-role access control
    secrets: Path | None = None  # where the run's credentials are kept (default: run_dir/secrets)
    tls: Tls | None = None  # TLS on the router's endpoint (then a tls/ endpoint)
    foxglove: tuple[str, int] | None = None  # serve the live scene to the Foxglove app here


RESTARTS = 3  # times a dead radio, or router, is started again within one run
RESTARTED = ("radio", "router")  # the world holds the clock while either is gone


def startup_allowance(n_agents: int) -> float:
    """Seconds the world waits for every process of a run of n_agents to come up: each agent
    plans its deployment (a cold Alg. 1) before it says it is up, which took 2.8 s a piece for
    50 agents on 400 x 400 here and 9.9 s on 800 x 800 (70 and 250 s of 2 cores), and 55 ms
    for 7 agents on the office; the rest of a start-up is about a second of imports each."""
    return 60.0 + 6.0 * n_agents


@dataclass
class Child:
    name: str
    proc: subprocess.Popen | ForkedProcess
    log: Path
    args: tuple[str, ...] = ()
    restarts: int = 0


@dataclass
class Supervisor:
    """The children of one run; `stop()` leaves none behind."""

    log_dir: Path
    server: ForkServer | None = None  # forks the children where it can
    children: list[Child] = field(default_factory=list)
    expected: set[str] = field(default_factory=set)

    def start(self, name: str, args: Sequence[str], restarts: int = 0) -> Child:
        log = self.log_dir / f"{name}.log"
        proc = None if self.server is None else self.server.spawn(list(args), log, append=bool(restarts))
        if proc is None:
            with open(log, "ab" if restarts else "wb") as fh:
                proc = subprocess.Popen(
                    [sys.executable, "-m", "deploy.cli", *args],
                    stdout=fh,
                    stderr=subprocess.STDOUT,
                    stdin=subprocess.DEVNULL,
                    env=node_env(),
                )
        child = Child(name, proc, log, tuple(args), restarts)
        self.children.append(child)
        return child

    def lost_agents(self) -> list[int]:
        """The agents whose processes have ended so far (killed, crashed, never started)."""
        return sorted(int(c.name.split("-")[1]) for c in self.children
                      if c.name.startswith("agent-") and c.proc.poll() is not None)  # fmt: skip

    def kill(self, name: str) -> None:
        """SIGKILL a child now (an injected fault); what follows is what any death brings."""
        for c in self.children:
            if c.name == name and c.proc.poll() is None:
                c.proc.kill()

    def expect_death(self, name: str) -> None:
        """A child that is meant to die (an injected agent-kill): its end is not a failure."""
        self.expected.add(name)

    def failed(self) -> Child | None:
        """A child whose end ends the run. Agents may die (robots are lost: the world leaves
        them where they stopped, radio off, and the team goes on); anything else may not."""
        for c in list(self.children):
            if c.proc.poll() is None or c.name in self.expected:
                continue
            if c.name in RESTARTED and c.proc.returncode != 0 and c.restarts < RESTARTS:
                # the world waits for a radio or a bus (bounded) and the trial goes on with the new one
                print(f"relink: the {c.name} {ended(c)}; restarting it", file=sys.stderr)
                self.children.remove(c)
                self.start(c.name, c.args, c.restarts + 1)
                continue
            if not c.name.startswith("agent-"):
                return c
            self.expected.add(c.name)
            print(f"relink: {c.name} {ended(c)}; the trial goes on without it", file=sys.stderr)
        return None

    def stop(self, grace_s: float = 5.0, last: str = "router") -> None:
        """Give the children `grace_s` to exit on their own (they do on `sim/end`), then
        terminate, then kill; the router goes last, after everyone who talks through it."""
        first = [c for c in self.children if c.name != last]
        deadline = time.monotonic() + grace_s
        for c in first:
            _wait_or(c.proc, deadline - time.monotonic(), c.proc.terminate)
        for c in first:
            _wait_or(c.proc, 2.0, c.proc.kill)
        for c in self.children:
            if c.name == last:
                _wait_or(c.proc, 0.0, c.proc.terminate)
                _wait_or(c.proc, 3.0, c.proc.kill)
        for c in self.children:
            c.proc.wait()
        if self.server is not None:
            self.server.close()


def node_env() -> dict[str, str]:
    return {**child_env(), "PYTHONUNBUFFERED": "1", SUPERVISED_ENV: str(os.getpid())}


def ended(child: Child) -> str:
    code = child.proc.returncode
    return f"was killed by signal {-code}" if code < 0 else f"exited with status {code}"


def _wait_or(proc: subprocess.Popen, timeout: float, then: Callable[[], None]) -> None:
    try:
        proc.wait(timeout=max(0.01, timeout))
    except subprocess.TimeoutExpired:
        then()


def _terminated(signum, frame) -> None:
    raise KeyboardInterrupt


def last_words(path: Path) -> str:
    """The last line of a child's log (what it said as it ended), or "" for an empty one."""
    try:
        text = path.read_text(errors="replace").strip().splitlines()
    except OSError:
        return ""
    return text[-1].strip() if text else ""


def launch(
    config: RunConfig,
    options: LaunchOptions,
    progress: Callable[[int, int], None] | None = None,
    trace: Trace | None = None,
) -> TrialResult:
    start = time.perf_counter()
    if options.connect is None:
        ensure_listenable(options.listen)  # before anything is made or started
    elif options.secure and options.secrets is None:
        raise LaunchError(
            f"--connect {options.connect}: a router relink did not start knows none of this run's "
            "credentials; give --secrets DIR (the `relink secrets` its --users and --acl came from) "
            "or --insecure for an open router"
        )
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminated)  # a plain `kill` cleans up like Ctrl-C
    server = ForkServer(node_env()) if sys.platform == "linux" else None  # imports while we plan
    try:
        return _launch(config, options, progress, trace, server, start)
    finally:
        if server is not None:
            server.close()


def _launch(
    config: RunConfig,
    options: LaunchOptions,
    progress: Callable[[int, int], None] | None,
    trace: Trace | None,
    server: ForkServer | None,
    start: float,
) -> TrialResult:
    scenario = generate(trial_world(config), config)
    keep_dir = options.out is not None
    run_dir = Path(options.out) if keep_dir else Path(tempfile.mkdtemp(prefix="relink-run-"))
    run_dir.mkdir(parents=True, exist_ok=True)
    scenario_file, config_file = run_dir / "scenario.relink", run_dir / "config.json"
    scenario.save(scenario_file)
    config_file.write_text(config.model_dump_json(indent=2))
    run_id = options.run
    keys = Keys(run_id)
    ep = options.connect or options.listen
    sup = Supervisor(run_dir, server)
    router_args = ["router", "--listen", ep]
    secrets_dir = None
    if options.secure:
        try:
            secrets_dir = provision(options.secrets or run_dir / "secrets", run_id, len(scenario.agents))
        except SecurityError as exc:
            raise LaunchError(str(exc)) from None
        print(
            f"relink: bus secured; a monitor attaches with --credentials {secrets_dir / 'monitor.cred'}",
            file=sys.stderr,
        )
        router_args += ["--users", str(secrets_dir / USERS_FILE), "--acl", str(secrets_dir / ACL_FILE)]

    if options.tls is not None:
        router_args += ["--tls-cert", str(options.tls.cert), "--tls-key", str(options.tls.key)]

    def common(user: str) -> list[str]:
        args = ["--run", run_id, "--connect", ep]
        if options.tls is not None:
            args += ["--tls-ca", str(options.tls.ca)]
        return args + (["--credentials", str(secrets_dir / f"{user}.cred")] if secrets_dir else [])

    ok = False
    live = None
    try:
        if options.foxglove is not None:  # a port in use is refused before any process starts
            from deploy.foxglove_live import FoxgloveError, LiveView

            try:
                live = LiveView(options.foxglove, keys)
            except FoxgloveError as exc:
                raise LaunchError(str(exc)) from None
            print(f"Foxglove: open connection {live.url}", file=sys.stderr, flush=True)
        # the launcher's session subscribes before any node starts, so nothing of a run is
        # missed (a recording holds every sample, a timeline's first faults go with tick 0);
        # it retries until the router listens, and the nodes' sessions do the same
        if options.connect is None:
            sup.start("router", router_args)
        with _launcher_bus(ep, keys, sup, secrets_dir, options) as bus:
            _start_world(sup, scenario, options, scenario_file, config_file, common)
            lost = {f.agent for t, f in options.timeline if lost_before_start(t, f)}
            _start_nodes(sup, scenario, config, common, scenario_file, config_file, lost)
            result = _supervise(bus, keys, sup, options, progress, trace, live)
            judged = solvable(scenario, config)  # while the nodes end: they start faster without it
        ok = True
    finally:
        if live is not None:
            live.close()
        sup.stop()
        if not keep_dir and ok:
            shutil.rmtree(run_dir, ignore_errors=True)
    return result.model_copy(update={"solvable": judged, "wall_s": time.perf_counter() - start})


def lost_before_start(t: float, fault: Fault) -> bool:
    """An agent-kill at t 0 is a robot lost before it is up: its process is killed as soon as
    it exists, and the world told (see _supervise)."""
    return t <= 0.0 and fault.kind == "agent-kill"


def _start_nodes(sup: Supervisor, scenario, config: RunConfig, common: Callable[[str], list[str]],
                 scenario_file: Path, config_file: Path, lost: set[int]) -> None:  # fmt: skip
    """Radio, base and every agent, each its own process; the agents in `lost` killed at once."""
    air = config.radio
    radio_args = ["radio", "--seed", str(config.seed), "--loss", str(air.loss)]
    radio_args += ["--latency", str(air.latency)]
    if air.bandwidth:
        radio_args += ["--bandwidth", str(air.bandwidth)]
    sup.start("radio", [*radio_args, *common("radio")])
    sup.start("base", ["base", *common(agent_user(BASE))])
    if sup.server is not None:
        sup.server.prepare(scenario_file, config_file)
    for i in range(len(scenario.agents)):
        sup.start(f"agent-{i}", ["agent", "--id", str(i), *common(agent_user(i))])
        if i in lost:
            sup.kill(f"agent-{i}")


def _start_world(sup: Supervisor, scenario, options: LaunchOptions, scenario_file: Path, config_file: Path,
                 common: Callable[[str], list[str]]) -> None:  # fmt: skip
    world_args = ["world", "--scenario", str(scenario_file), "--config", str(config_file)]
    startup_s = options.startup_s
    if startup_s is None:
        startup_s = startup_allowance(len(scenario.agents))
    world_args += ["--deadline", str(options.deadline_s), "--startup", str(startup_s)]
    world_args += ["--hang", str(options.hang_s)]
    if options.realtime:
        world_args += ["--realtime", str(options.realtime)]
    sup.start("world", [*world_args, *common("world")])


def _launcher_bus(
    ep: str, keys: Keys, sup: Supervisor, secrets_dir: Path | None, options: LaunchOptions
) -> Bus:
    """The launcher's own session (as the operator), subscribed to what it watches: the
    trial's end, the world's state and the faults, or everything when it records."""
    operator = Credentials.load(secrets_dir / "operator.cred") if secrets_dir else None
    try:
        bus = Bus("launcher", [ep], credentials=operator, tls=options.tls)
    except SessionError as exc:
        dead = sup.failed()
        if dead is not None and dead.name == "router":
            raise LaunchError(f"the router could not listen on {ep}: {last_words(dead.log)}") from None
        raise LaunchError(str(exc)) from None
    if options.record is not None or options.foxglove is not None:
        bus.subscribe(keys.all(), "any")
    else:
        for key in (keys.end(), keys.state(), keys.ctl("fault")):
            bus.subscribe(key, "any")
    return bus


def _supervise(
    bus: Bus,
    keys: Keys,
    sup: Supervisor,
    options: LaunchOptions,
    progress: Callable[[int, int], None] | None,
    trace: Trace | None,
    live: LiveView | None = None,
) -> TrialResult:
    sent = 0
    started = False  # the world is ticking (it publishes its state from tick 0 on)
    said_lost = 0.0  # when the agents lost before the start were last told to the world
    last_k = -1  # the last state taken (a state is said again after a bus outage)
    router_kill_at: float | None = None

    # the agents lost before the start were killed as they started: told to the world below
    timeline = [(t, f) for t, f in options.timeline if not lost_before_start(t, f)]
    recorder = None
    if options.record is not None:
        from deploy.recording import Recorder

        recorder = Recorder(options.record)
    taps = [t for t in (recorder, live) if t is not None]  # each takes every sample of the run
    if taps:
        mission = None
        while mission is None and sup.failed() is None:
            mission = bus.fetch(keys.mission(), timeout=1.0)
        for tap in taps if mission is not None else ():
            tap.write(keys.mission(), mission, time.time_ns())
    try:
        while True:
            d = bus.recv(timeout=0.25)
            if live is not None:
                live.refresh_if_due()
            for tap in taps if d is not None else ():
                tap.write(d.key, d.payload, time.time_ns())
            if d is not None and d.key == keys.end():
                end = bus.decode(d, TrialEnd)
                if end is not None:
                    return end.result
            if d is not None and d.key == keys.ctl("fault"):
                fault = bus.decode(d, Fault)
                if fault is not None and fault.kind == "agent-kill":
                    sup.expect_death(f"agent-{fault.agent}")
                if fault is not None and fault.kind == "router-restart" and options.connect is None:
                    router_kill_at = time.monotonic() + 0.2  # the world records it first
            if router_kill_at is not None and time.monotonic() >= router_kill_at:
                sup.kill("router")
                router_kill_at = None
            if d is not None and d.key == keys.state():
                state = bus.decode(d, WorldState)
                started = started or state is not None
                if state is not None and state.k > last_k:
                    last_k = state.k
                    if progress is not None:
                        progress(state.k, state.max_ticks)
                    if trace is not None:
                        trace.positions.append([(p.x, p.y) for p in state.poses])
                        trace.status = dict(state.status)
                    now = due(timeline, sent, state.t)
                    for _, fault in timeline[sent:now]:
                        bus.publish(keys.ctl("fault"), encode(fault))
                    sent = now
            dead = sup.failed()
            if not started and time.monotonic() - said_lost > 1.0:
                # a robot lost before it was up has no liveliness to lose: the world is told (again
                # each second, until it ticks: it may not have been listening yet)
                for i in sup.lost_agents():
                    bus.publish(keys.ctl("fault"), encode(Fault(kind="agent-kill", agent=i)))
                said_lost = time.monotonic()
            if dead is not None:
                time.sleep(0.5)  # the world may have ended the trial and the end be on its way
                d = bus.recv(timeout=0.5)
                while d is not None:
                    if d.key == keys.end() and (end := bus.decode(d, TrialEnd)) is not None:
                        return end.result
                    d = bus.recv(timeout=0.1)
                again = f" ({dead.restarts} restarts)" if dead.restarts else ""
                said = last_words(dead.log) or "(nothing in its log)"
                raise LaunchError(
                    f"{dead.name} {ended(dead)}{again} before the trial ended: {said} (its log: {dead.log})"
                )
    finally:
        if recorder is not None:
            recorder.close()
