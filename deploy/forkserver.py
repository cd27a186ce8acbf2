"""A run's node processes forked from one server that has imported them already.

A run starts about a dozen Python processes, and each pays about half a second of CPU for
its imports (numpy, pydantic, zenoh, relink) before it does anything; on a machine of two
cores that is most of a short run's wall time. The server pays them once: the launcher starts
it with `subprocess`, it imports every node module and then forks a child per request, which
points its output at its log and runs the CLI's main with its arguments, as
`python -m deploy.cli ARGS` would, with those arguments as its command line (`ps`, `pkill -f`).

Forking is safe here because the server never opens a Zenoh session and forks only while it
has one thread (checked before each fork; it refuses otherwise and the launcher starts the
process itself). It is its children's parent, so it reports each child's pid and, when the
child ends, its exit status as `subprocess` gives it (-N for a signal). It ends when the
launcher's end of its stdin closes, and its children, watching their parent, end with it.
Requests and reports are JSON lines on its stdin and stdout.
"""

from __future__ import annotations

import ctypes
import gc
import importlib
import json
import logging
import os
import select
import signal
import subprocess
import sys
import threading
import time
import traceback
from pathlib import Path

from deploy.child_env import NODE_MODULES
from protocol.transport.bus import SUPERVISED_ENV

POLL_S = 0.05  # how often the server looks for children that ended
TITLE_ROOM = 4096  # bytes of command line the server starts with, for its children's to fit in


class ForkServer:
    """The launcher's handle on the server: `spawn` a node, as `subprocess.Popen` would."""

    def __init__(self, env: dict[str, str]) -> None:
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "deploy.forkserver", "." * TITLE_ROOM],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env=env,
        )
        self._lock = threading.Lock()
        self._replies: list[dict] = []
        self._arrived = threading.Condition(self._lock)
        self._children: dict[int, ForkedProcess] = {}
        self._reader = threading.Thread(target=self._read, name="forkserver", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self._proc.stdout:
            report = json.loads(line)
            with self._lock:
                if "ended" in report:
                    child = self._children.get(report["ended"])
                    if child is not None:
                        child.returncode = report["returncode"]
                elif "pid" in report:
                    self._replies.append(report)
                self._arrived.notify_all()
        with self._lock:  # the server is gone: its children end with it
            for child in self._children.values():
                if child.returncode is None and not _alive(child.pid):
                    child.returncode = -signal.SIGKILL
            self._arrived.notify_all()

    def prepare(self, scenario: Path, config: Path) -> None:
        """Have the server make what every agent of this trial makes before its first tick
        (agent.node.warm), so that the agents forked after it start with it made."""
        self._send({"prepare": {"scenario": str(scenario), "config": str(config)}})

    def _send(self, request: dict) -> bool:
        try:
            self._proc.stdin.write(json.dumps(request).encode() + b"\n")
            self._proc.stdin.flush()
        except (BrokenPipeError, ValueError):
            return False
        return True

    def spawn(self, args: list[str], log: Path, append: bool, timeout: float = 10.0) -> ForkedProcess | None:
        """A child running `relink ARGS` with its output in `log`, or None where the server
        cannot fork one (then start the process another way)."""
        if not self._send({"args": args, "log": str(log), "append": append}):
            return None
        deadline = time.monotonic() + timeout
        with self._lock:
            while not self._replies and self._proc.poll() is None and time.monotonic() < deadline:
                self._arrived.wait(0.1)
            if not self._replies:
                return None
            pid = self._replies.pop(0).get("pid")
            if pid is None:
                return None
            child = self._children[pid] = ForkedProcess(pid, self, args)
            return child

    def wait_for(self, child: ForkedProcess, timeout: float | None) -> None:
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._lock:
            while child.returncode is None:
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    raise subprocess.TimeoutExpired(child.args, timeout)
                self._arrived.wait(0.1 if left is None else min(left, 0.1))
                if child.returncode is None and self._proc.poll() is not None and not _alive(child.pid):
                    child.returncode = -signal.SIGKILL  # the server is gone, and it with it

    def close(self) -> None:
        """End the server (its children should have ended first: they end with it)."""
        if self._proc.stdin.closed:
            return
        try:
            self._proc.stdin.close()
        except OSError:
            pass
        try:
            self._proc.wait(timeout=3.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._reader.join(timeout=3.0)


class ForkedProcess:
    """A forked child, with the part of `subprocess.Popen`'s interface a supervisor uses."""

    def __init__(self, pid: int, server: ForkServer, args: list[str]) -> None:
        self.pid, self.args = pid, args
        self.returncode: int | None = None
        self._server = server

    def poll(self) -> int | None:
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        self._server.wait_for(self, timeout)
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.returncode is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _one_thread() -> bool:
    return threading.active_count() == 1 and len(os.listdir("/proc/self/task")) == 1


def set_command_line(args: list[str]) -> None:
    """Write this process's command line, as /proc/PID/cmdline and `ps` show it, in the room
    the kernel gave its arguments (cut where longer; NUL-padded, so it reads as arguments)."""
    stat = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
    start, end = int(stat[45]), int(stat[46])  # fields 48 and 49: arg_start, arg_end
    room = end - start
    data = b"\0".join(a.encode(errors="replace") for a in args)[: room - 1]
    ctypes.memmove(start, data.ljust(room, b"\0"), room)


def _child(args: list[str], fd: int) -> int:
    """In the forked child: become `python -m deploy.cli ARGS`, its output on `fd` (its log)."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.close(null)
    sys.argv = [sys.argv[0], *args]
    set_command_line([sys.executable, "-m", "deploy.cli", *args])
    from deploy.cli import main

    try:
        code = main(args)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:
        traceback.print_exc()
        code = 1
    return code


def _prepare(scenario: str, config: str) -> str | None:
    """agent.node.warm for the trial in these files; what went wrong, or None."""
    from agent.node import warm
    from protocol.config import RunConfig
    from world_sim.scenario import Scenario, mission_of

    try:
        config_ = RunConfig.model_validate_json(Path(config).read_text())
        warm(mission_of(Scenario.load(scenario), config_))
    except Exception as exc:  # the agents then make it themselves, as they would have
        return f"{type(exc).__name__}: {exc}"
    return None


def serve() -> int:
    for name in NODE_MODULES:
        importlib.import_module(name)
    os.environ[SUPERVISED_ENV] = str(os.getpid())  # my children watch me, as I watch the launcher
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the children; the launcher ends me
    set_command_line([sys.executable, "-m", "deploy.forkserver"])
    out = sys.stdout
    running: set[int] = set()
    pending = bytearray()  # what has come of the next request

    def report(obj: dict) -> None:
        out.write(json.dumps(obj) + "\n")
        out.flush()

    while True:
        for pid in list(running):
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                running.discard(pid)
                report({"ended": pid, "returncode": os.waitstatus_to_exitcode(status)})
        if b"\n" not in pending:
            readable, _, _ = select.select([0], [], [], POLL_S)
            if not readable:
                continue
            chunk = os.read(0, 1 << 16)
            if not chunk:
                return 0  # the launcher is gone or done
            pending += chunk
            if b"\n" not in pending:
                continue
        line, _, rest = bytes(pending).partition(b"\n")
        pending[:] = rest
        request = json.loads(line)
        if "prepare" in request:
            report({"prepared": _prepare(**request["prepare"])})
            continue
        if not _one_thread():
            report({"pid": None, "why": "more than one thread"})
            continue
        try:  # opened here, so that the log is there when the launcher hears of the child
            flags = os.O_WRONLY | os.O_CREAT | (os.O_APPEND if request["append"] else os.O_TRUNC)
            log = os.open(request["log"], flags, 0o644)
        except OSError as exc:
            report({"pid": None, "why": str(exc)})
            continue
        gc.freeze()  # what the children inherit is never traversed by their collector: not copied
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                code = _child(request["args"], log)
            finally:
                logging.shutdown()
                for stream in (sys.stdout, sys.stderr):
                    try:
                        stream.flush()
                    except (OSError, ValueError):
                        pass
                os._exit(code)
        os.close(log)
        running.add(pid)
        report({"pid": pid})


if __name__ == "__main__":
    sys.exit(serve())
