"""The `fast` distance-field backend: a second-order fast marching method compiled ahead of time.

The kernel (agent/_fmm.c, built by `pip install`) releases the GIL, so the fields one plan
needs march in parallel on threads, and it costs little more than the cells it accepts, so a
band is about as cheap as its area. It takes cells from a bucket queue in a fixed order (by
slot of value, then first in first out, seeds in cell order): the order, and so every value,
is a function of the map and the seed alone, the same on every call and every thread, and a
march stopped at a distance gives exactly the values the whole march gives to the cells it
accepted. Nothing is compiled at run time: an agent pays no JIT in memory or start-up.
"""

from __future__ import annotations

import numpy as np

from agent import _fmm


def march(
    occupied: np.ndarray,
    seed_rows: np.ndarray,
    seed_cols: np.ndarray,
    seed_values: np.ndarray,
    h: float,
    limit: float,
) -> np.ndarray:
    """Distances from the seed cells (given their exact values) to every free cell the front
    reaches, on cells of side `h`; inf elsewhere and on occupied cells. Past `limit` the march
    stops: the cells accepted by then hold what the whole march gives them, the others inf."""
    ny, nx = occupied.shape
    out = np.empty((ny, nx))
    _fmm.march(
        np.ascontiguousarray(occupied, dtype=np.bool_).view(np.uint8),
        ny,
        nx,
        np.ascontiguousarray(seed_rows, dtype=np.int64),
        np.ascontiguousarray(seed_cols, dtype=np.int64),
        np.ascontiguousarray(seed_values, dtype=np.float64),
        float(h),
        float(limit),
        out,
    )
    return out
