"""Alg. 1 l. 3: agents to relay goals by the Hungarian method, on scipy's solver."""

from __future__ import annotations

import functools
import importlib.machinery
import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

UNREACHABLE_COST = 1e9  # large and finite: linear_sum_assignment rejects inf


@functools.cache
def _scipy_solver() -> Callable:
    """scipy's linear_sum_assignment, loaded alone where scipy ships it as the compiled module
    `scipy.optimize._lsap`: the same solver (the same assignment on ties, which a trial's
    course can turn on) without the rest of scipy.optimize, which costs an agent process
    about 50 MB and a second of start-up. Elsewhere, the public import."""
    name = "scipy.optimize._lsap"
    if name in sys.modules:
        return sys.modules[name].linear_sum_assignment
    try:
        import scipy

        folder = Path(scipy.__file__).parent / "optimize"
        path = next(
            p for p in folder.iterdir() if p.name.startswith("_lsap.") and p.suffix in (".so", ".pyd")
        )
        loader = importlib.machinery.ExtensionFileLoader(name, str(path))
        module = importlib.util.module_from_spec(importlib.util.spec_from_loader(name, loader))
        loader.exec_module(module)
        sys.modules[name] = module  # what scipy.optimize itself imports, if it is imported later
        return module.linear_sum_assignment
    except (ImportError, StopIteration, OSError, AttributeError):
        from scipy.optimize import linear_sum_assignment

        return linear_sum_assignment


def linear_sum_assignment(cost: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return _scipy_solver()(cost)


def assign(cost: np.ndarray) -> list[tuple[int, int]] | None:
    """Hungarian assignment of agents (rows) to goals (columns) minimising total distance.

    Every goal gets one agent; with more agents than goals the spare ones get none. inf
    (unreachable) becomes a large finite cost, and an assignment that needs one is None.
    """
    cost = np.where(np.isfinite(cost), cost, UNREACHABLE_COST)
    if cost.shape[0] < cost.shape[1]:
        return None
    rows, cols = linear_sum_assignment(cost)
    if np.any(cost[rows, cols] >= UNREACHABLE_COST):
        return None
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True)]
