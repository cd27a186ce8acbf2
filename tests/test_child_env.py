"""The environment a run's processes start with: bytecode they need not compile, one BLAS thread."""

from __future__ import annotations

import subprocess
import sys

from deploy import child_env
from tests.procs import ROOT

# every module a node imports has its bytecode where the process looks for it
CHECK = """
import importlib.util, os, sys
import agent.node, world_sim.node, radio.node, deploy.router
files = [m.__file__ for m in list(sys.modules.values()) if str(getattr(m, "__file__", "")).endswith(".py")]
missing = [f for f in files if not os.path.exists(importlib.util.cache_from_source(f))]
print(len(files), missing[:3])
sys.exit(1 if missing or not sys.pycache_prefix else 0)
"""


def test_children_start_with_one_blas_thread_unless_the_user_chose(monkeypatch):
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    assert child_env.child_env()["OPENBLAS_NUM_THREADS"] == "1"
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "4")
    assert child_env.child_env()["OPENBLAS_NUM_THREADS"] == "4"


def test_where_python_writes_no_bytecode_the_children_read_relinks_compiled_cache(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "dont_write_bytecode", True)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    child_env.compiled_cache.cache_clear()
    try:
        env = child_env.child_env()
    finally:
        child_env.compiled_cache.cache_clear()
    assert env["PYTHONPYCACHEPREFIX"] == str(tmp_path / "relink" / "pycache")
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    done = subprocess.run([sys.executable, "-c", CHECK], env=env, cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


def test_a_cache_that_cannot_be_written_leaves_the_children_as_they_were(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setattr(sys, "dont_write_bytecode", True)
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))  # a file: no directory can be made in it
    child_env.compiled_cache.cache_clear()
    try:
        assert "PYTHONPYCACHEPREFIX" not in child_env.child_env()
    finally:
        child_env.compiled_cache.cache_clear()


# what an agent process loads: the CLI and the node, as `relink agent` does
AGENT_IMPORTS = """
import sys
import deploy.cli
heavy = ("scipy.ndimage", "scipy.optimize", "matplotlib", "world_sim", "radio", "deploy.trials",
         "deploy.recording", "deploy.inproc", "mcap", "foxglove", "rosbags")

def agent(args):  # in place of the node's loop: what was loaded by the time it would start
    import agent.node
    print(sorted(m for m in sys.modules if m.split(".")[0] in heavy or m in heavy))
    return 0

deploy.cli.cmd_agent = agent
sys.exit(deploy.cli.main(["agent", "--id", "0"]))
"""


def test_an_agent_process_loads_neither_the_world_the_radio_nor_the_tools():
    """Twelve processes start at once on a run: every module one of them loads for nothing is
    paid twelve times (a user-error list that imported the trial generator cost each about
    0.4 s of CPU)."""
    done = subprocess.run([sys.executable, "-c", AGENT_IMPORTS], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
