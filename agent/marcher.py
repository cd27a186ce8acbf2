"""The `fast` distance-field backend: a second-order fast marching method compiled with numba.

It releases the GIL, so the fields one plan needs march in parallel on threads, and it costs
little more than the cells it accepts, so a band is about as cheap as its area. The march
takes cells from a bucket queue in a fixed order (by slot of value, then first in first out,
seeds in cell order): the order, and so every value, is a function of the map and the seed
alone, the same on every call and every thread, and a march stopped at a distance gives
exactly the values the whole march gives to the cells it accepted.

The kernel compiles on first use (a few seconds) into numba's on-disk cache; `warm()` does it
ahead, so that no agent pays for it in its first tick.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

FAR, TRIAL, KNOWN, BLOCKED = 0, 1, 2, 3


@njit(cache=True, nogil=True)
def _axis(t, state, r, c, dr, dc, ny, nx):
    """The upwind neighbour along one axis: (value, second-order value or inf)."""
    best, second = math.inf, math.inf
    for s in (-1, 1):
        r1, c1 = r + s * dr, c + s * dc
        if 0 <= r1 < ny and 0 <= c1 < nx and state[r1, c1] == KNOWN and t[r1, c1] < best:
            best = t[r1, c1]
            second = math.inf
            r2, c2 = r1 + s * dr, c1 + s * dc
            if 0 <= r2 < ny and 0 <= c2 < nx and state[r2, c2] == KNOWN and t[r2, c2] <= best:
                second = t[r2, c2]
    return best, second


@njit(cache=True, nogil=True)
def _update(t, state, r, c, ny, nx, h):
    """The value of cell (r, c) from its known neighbours: the quadratic of the eikonal
    equation |grad T| = 1 with second-order one-sided differences where two known cells line
    up, first-order ones otherwise, dropping an axis whose neighbour the front has not passed."""
    a1, a2 = _axis(t, state, r, c, 1, 0, ny, nx)
    b1, b2 = _axis(t, state, r, c, 0, 1, ny, nx)
    if b1 < a1:
        a1, a2, b1, b2 = b1, b2, a1, a2
    # a1 <= b1: the smaller axis first; try both axes, then the smaller alone
    for axes in (2, 1):
        qa, qb, qc = 0.0, 0.0, -h * h
        for k in range(axes):
            v1, v2 = (a1, a2) if k == 0 else (b1, b2)
            if v1 == math.inf:
                continue
            if v2 != math.inf:
                w, m = 2.25, (4.0 * v1 - v2) / 3.0
            else:
                w, m = 1.0, v1
            qa += w
            qb -= 2.0 * w * m
            qc += w * m * m
        if qa == 0.0:
            return math.inf
        disc = qb * qb - 4.0 * qa * qc
        if disc >= 0.0:
            value = (-qb + math.sqrt(disc)) / (2.0 * qa)
            if axes == 1 or value >= b1:
                return value
    return a1 + h


SLOTS = 64  # buckets in the ring: a new value is at most one cell (+ a slot) past the front
SLOT_CELLS = 0.1  # a bucket's width, in cells


@njit(cache=True, nogil=True)
def march(occupied, seed_rows, seed_cols, seed_values, h, limit):
    """Distances from the seed cells (given their exact values) to every free cell the front
    reaches; inf elsewhere and on occupied cells. Past `limit` the march stops: the cells
    accepted by then hold what the whole march gives them, the others read inf.

    The front is a bucket queue (Yatziv, Bartesaghi and Sapiro 2006): cells binned by value
    in slots of SLOT_CELLS cells, first in first out within a slot, in a ring of SLOTS."""
    ny, nx = occupied.shape
    t = np.full((ny, nx), np.inf)
    state = np.zeros((ny, nx), dtype=np.uint8)
    for r in range(ny):
        for c in range(nx):
            if occupied[r, c]:
                state[r, c] = BLOCKED
    delta = SLOT_CELLS * h
    cap = 4 * ny * nx + seed_rows.shape[0] + 16
    entry_cell = np.empty(cap, dtype=np.int64)
    entry_next = np.empty(cap, dtype=np.int64)
    head = np.full(SLOTS, -1, dtype=np.int64)
    tail = np.full(SLOTS, -1, dtype=np.int64)
    used = 0
    live = 0
    cur = -1
    for i in range(seed_rows.shape[0]):
        r, c = seed_rows[i], seed_cols[i]
        if state[r, c] != BLOCKED and seed_values[i] < t[r, c]:
            t[r, c] = seed_values[i]
            state[r, c] = TRIAL
    for r in range(ny):  # seeds enter in cell order, each once
        for c in range(nx):
            if state[r, c] == TRIAL:
                b = int(t[r, c] / delta)
                if cur < 0 or b < cur:
                    cur = b
    for r in range(ny):
        for c in range(nx):
            if state[r, c] == TRIAL:
                slot = int(t[r, c] / delta) % SLOTS
                entry_cell[used] = r * nx + c
                entry_next[used] = -1
                if head[slot] < 0:
                    head[slot] = used
                else:
                    entry_next[tail[slot]] = used
                tail[slot] = used
                used += 1
                live += 1
    while live > 0:
        if cur * delta > limit:
            break
        slot = cur % SLOTS
        while head[slot] >= 0:
            e = head[slot]
            head[slot] = entry_next[e]
            if head[slot] < 0:
                tail[slot] = -1
            live -= 1
            cell = entry_cell[e]
            r, c = cell // nx, cell % nx
            if state[r, c] == KNOWN:
                continue
            b = int(t[r, c] / delta)
            if b > cur:
                continue  # a stale entry: the cell has a newer one, in its own slot
            state[r, c] = KNOWN
            for k in range(4):
                r1 = r + (k == 1) - (k == 0)
                c1 = c + (k == 3) - (k == 2)
                if 0 <= r1 < ny and 0 <= c1 < nx and state[r1, c1] != KNOWN and state[r1, c1] != BLOCKED:
                    v = _update(t, state, r1, c1, ny, nx, h)
                    if v < t[r1, c1]:
                        t[r1, c1] = v
                        state[r1, c1] = TRIAL
                        into = max(int(v / delta), cur) % SLOTS
                        entry_cell[used] = r1 * nx + c1
                        entry_next[used] = -1
                        if head[into] < 0:
                            head[into] = used
                        else:
                            entry_next[tail[into]] = used
                        tail[into] = used
                        used += 1
                        live += 1
        cur += 1
    for r in range(ny):
        for c in range(nx):
            if state[r, c] != KNOWN:
                t[r, c] = math.inf
    return t


def warm() -> None:
    """Compile (or load from numba's cache) the kernel now."""
    occupied = np.zeros((4, 4), dtype=np.bool_)
    one = np.zeros(1, dtype=np.int64)
    march(occupied, one, one, np.zeros(1), 1.0, math.inf)
