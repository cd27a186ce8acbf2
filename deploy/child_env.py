"""The environment of the processes a run starts: what makes a dozen of them cheap to start.

A run starts about a dozen Python processes on a machine of a few cores, so what each one costs
before its first tick is paid a dozen times over:

- With `PYTHONDONTWRITEBYTECODE` set, every process compiles relink's modules from source (about
  0.4 s of CPU each). They are compiled once into a cache of relink's own, out of the source
  tree the setting keeps clean, and the children read them there (`PYTHONPYCACHEPREFIX`).
- numpy starts a BLAS thread per core on import (0.15 s of CPU); a node multiplies no matrices
  worth a thread, so one is asked for, unless the user chose a number.
"""

from __future__ import annotations

import compileall
import importlib
import os
import sys
from functools import lru_cache
from pathlib import Path

PACKAGES = ("protocol", "agent", "world_sim", "radio", "deploy")  # relink's own, beside this one
NODE_MODULES = ("deploy.cli", "agent.node", "world_sim.node", "radio.node", "deploy.router")
ONE_THREAD = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")


def child_env() -> dict[str, str]:
    """os.environ with what the processes of a run should start with."""
    env = dict(os.environ)
    for var in ONE_THREAD:
        env.setdefault(var, "1")
    if sys.dont_write_bytecode:
        prefix = compiled_cache()
        if prefix is not None:
            env["PYTHONPYCACHEPREFIX"] = str(prefix)
    return env


def cache_dir() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "relink"


@lru_cache(maxsize=1)
def compiled_cache() -> Path | None:
    """Bytecode, under a prefix of relink's cache, of every module the nodes import (the
    prefix holds all of a process's bytecode, the standard library's too) and of relink's own
    packages, compiled again only where a source changed; None where it cannot be written:
    the children then compile from source, as they would have."""
    for name in NODE_MODULES:
        importlib.import_module(name)
    root = Path(__file__).resolve().parents[1]
    files = {str(getattr(m, "__file__", "")) for m in list(sys.modules.values())}
    files = {f for f in files if f.endswith(".py")}
    files.update(str(f) for p in PACKAGES for f in (root / p).rglob("*.py"))
    prefix = cache_dir() / "pycache"
    before = sys.pycache_prefix
    sys.pycache_prefix = str(prefix)  # where compileall writes, as the children will look
    try:
        prefix.mkdir(parents=True, exist_ok=True)
        ok = all([compileall.compile_file(f, quiet=2) for f in sorted(files)])
    except OSError:
        ok = False
    finally:
        sys.pycache_prefix = before
    return prefix if ok else None
