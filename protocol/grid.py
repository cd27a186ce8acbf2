"""Occupancy grid shared by the world, the radio and every robot.

Row index is y, column index is x (REP-103: metres, x right, y up). A cell (row, col)
covers [x0 + col*res, x0 + (col+1)*res) x [y0 + row*res, y0 + (row+1)*res).
Anything outside the grid counts as occupied: a robot cannot leave the map.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    occupied: np.ndarray  # bool (rows = y, cols = x)
    resolution: float = 0.5
    origin: tuple[float, float] = (0.0, 0.0)
    _digest: list = field(default_factory=list, repr=False, compare=False)
    _flat: list = field(default_factory=list, repr=False, compare=False)

    def __post_init__(self) -> None:
        occ = np.ascontiguousarray(self.occupied, dtype=bool)
        occ.setflags(write=False)
        object.__setattr__(self, "occupied", occ)
        if occ.ndim != 2 or occ.size == 0:
            raise ValueError("an occupancy grid must be a non-empty 2-D array")
        if not self.resolution > 0:
            raise ValueError("grid resolution must be positive")
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape

    @property
    def width(self) -> float:
        return self.occupied.shape[1] * self.resolution

    @property
    def height(self) -> float:
        return self.occupied.shape[0] * self.resolution

    @property
    def digest(self) -> str:
        """Content hash: two grids with the same cells share cached fields."""
        if not self._digest:
            h = hashlib.blake2b(digest_size=12)
            h.update(np.asarray(self.shape, dtype=np.int64).tobytes())
            h.update(np.asarray([self.resolution, *self.origin]).tobytes())
            h.update(np.packbits(self.occupied).tobytes())
            self._digest.append(h.hexdigest())
        return self._digest[0]

    @property
    def flat_occupied(self) -> bytes:
        """The cells row-major as bytes (1 = occupied): a cell read in a Python loop (line of
        sight) costs a fraction of a numpy element read."""
        if not self._flat:
            self._flat.append(self.occupied.tobytes())
        return self._flat[0]

    def to_cells(self, x: float, y: float) -> tuple[float, float]:
        """Metres to continuous cell coordinates (col, row) = (u, v)."""
        return (x - self.origin[0]) / self.resolution, (y - self.origin[1]) / self.resolution

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        u, v = self.to_cells(x, y)
        return int(np.floor(v)), int(np.floor(u))

    def center_of(self, row: int, col: int) -> tuple[float, float]:
        return (
            self.origin[0] + (col + 0.5) * self.resolution,
            self.origin[1] + (row + 0.5) * self.resolution,
        )

    def in_bounds(self, row: int, col: int) -> bool:
        return 0 <= row < self.shape[0] and 0 <= col < self.shape[1]

    def is_occupied_cell(self, row: int, col: int) -> bool:
        return not self.in_bounds(row, col) or bool(self.occupied[row, col])

    def is_free(self, x: float, y: float) -> bool:
        return not self.is_occupied_cell(*self.cell_of(x, y))

    def cells_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised `cell_of` for an (..., 2) array of points."""
        xy = np.asarray(xy, dtype=float)
        cols = np.floor((xy[..., 0] - self.origin[0]) / self.resolution).astype(np.int64)
        rows = np.floor((xy[..., 1] - self.origin[1]) / self.resolution).astype(np.int64)
        return rows, cols

    def occupied_at(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Vectorised occupancy lookup; out of bounds reads as occupied."""
        ny, nx = self.shape
        inside = (rows >= 0) & (rows < ny) & (cols >= 0) & (cols < nx)
        out = np.ones(np.shape(rows), dtype=bool)
        out[inside] = self.occupied[rows[inside], cols[inside]]
        return out

    def with_cells(self, rows, cols, occupied: bool | np.ndarray) -> OccupancyGrid:
        occ = self.occupied.copy()
        occ[np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)] = occupied
        return OccupancyGrid(occ, self.resolution, self.origin)

    def with_occupied(self, occupied: np.ndarray) -> OccupancyGrid:
        return OccupancyGrid(occupied, self.resolution, self.origin)

    def cells_rect(self, r0: int, r1: int, c0: int, c1: int) -> tuple[float, float, float, float]:
        """The rectangle x, y, w, h (metres) that rows r0..r1 x cols c0..c1 cover: rect_cells' inverse."""
        x0, y0 = self.origin
        res = self.resolution
        return (x0 + c0 * res, y0 + r0 * res, (c1 - c0 + 1) * res, (r1 - r0 + 1) * res)

    def rect_cells(self, x: float, y: float, w: float, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Cells the rectangle [x, x+w) x [y, y+h) (metres) overlaps, clipped to the grid."""
        r0, c0 = self.cell_of(x + 1e-9, y + 1e-9)
        r1, c1 = self.cell_of(x + w - 1e-9, y + h - 1e-9)
        r0, c0 = max(r0, 0), max(c0, 0)
        r1, c1 = min(r1, self.shape[0] - 1), min(c1, self.shape[1] - 1)
        rr, cc = np.mgrid[r0 : r1 + 1, c0 : c1 + 1]
        return rr.ravel(), cc.ravel()
