"""Running relink's processes from tests: a free loopback endpoint per test, the CLI as a
subprocess (never a fork), and the live processes of a run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from deploy.child_env import child_env
from protocol.transport.session import free_loopback_endpoint as free_endpoint  # noqa: F401

ROOT = Path(__file__).resolve().parents[1]


def relink(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    """`relink ARGS` run to its end from the repository's root, its output captured as text."""
    return subprocess.run(
        [sys.executable, "-m", "deploy.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
        env=child_env(),
    )


def start(*args: str, new_session: bool = False, netns: str | None = None) -> subprocess.Popen:
    """`relink ARGS` started from the repository's root, its output piped as text; with
    `new_session` it leads a process group of its own (to signal it and its children at once);
    with `netns` it runs in that network namespace (a host of its own)."""
    inside = ["ip", "netns", "exec", netns] if netns else []
    return subprocess.Popen(
        [*inside, sys.executable, "-m", "deploy.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        env=child_env(),
        start_new_session=new_session,
    )


def processes_of(marker: str) -> list[int]:
    """Pids of live processes with this argument (every child of a run names its endpoint)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
            state = (entry / "stat").read_text().split()[2]
        except OSError:
            continue
        if marker.encode() in argv and state != "Z":
            pids.append(int(entry.name))
    return pids


def without_wall(result: dict) -> dict:
    """A result without its wall time, the one field two runs of a seed may differ in."""
    return {k: v for k, v in result.items() if k != "wall_s"}
