"""Belief: the prior map plus change records, merged so that delivery order never matters.

A record says "cell (row, col) was seen occupied/free at time t by observer o". Per cell
the greatest record wins, ordered by (t, observer, occupied): a total order, so merge is
a per-cell maximum and therefore commutative, associative and idempotent.
"""

from __future__ import annotations

import bisect
import hashlib
from collections.abc import Iterable, Mapping
from typing import NamedTuple

import numpy as np

from protocol.grid import OccupancyGrid
from protocol.lidar import angle_increment, angle_min, cast, seen_cells
from protocol.messages import CellRecord

Cell = tuple[int, int]


class Stamp(NamedTuple):
    """A cell's record without the cell, its fields in the order records are compared in."""

    t: float
    observer: int
    occupied: bool


def _stamp(rec: CellRecord) -> Stamp:
    return Stamp(float(rec[3]), int(rec[4]), bool(rec[2]))


def merge_records(base: Mapping[Cell, Stamp], incoming: Iterable[CellRecord]) -> dict[Cell, Stamp]:
    """Pure merge: the newest record per cell."""
    out = dict(base)
    for rec in incoming:
        cell, st = (int(rec[0]), int(rec[1])), _stamp(rec)
        old = out.get(cell)
        if old is None or st > old:
            out[cell] = st
    return out


def as_records(stamps: Mapping[Cell, Stamp]) -> list[CellRecord]:
    return [(r, c, occ, t, o) for (r, c), (t, o, occ) in sorted(stamps.items())]


class Belief:
    """What one node believes the map is. Mutable shell around the pure merge."""

    def __init__(self, prior: OccupancyGrid, watch: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        self.prior = prior
        self.stamps: dict[Cell, Stamp] = {}
        self._known = np.zeros(prior.shape, dtype=bool)  # the cells of `stamps`, as an array
        self._said: dict[Cell, bytes] = {}  # each stamp as the digest reads it, made once
        # cells worth a record even when seen as believed (doors: "looked at, still closed"
        # is news for a team that must not take an unseen door for an open one)
        self._watch = np.zeros(prior.shape, dtype=bool)
        if watch is not None:
            self._watch[watch] = True
        self._watch_cells = np.argwhere(self._watch)
        self._watch_centres: tuple[np.ndarray, np.ndarray] | None = None  # of _watch_cells, when current
        self._grid: OccupancyGrid | None = prior
        self._digest: str | None = None
        # version vector: observer -> newest record time seen from it (held or superseded)
        self.held: dict[int, float] = {}
        self._by_observer: dict[int, list[tuple[float, Cell]]] = {}
        self._quiet: tuple | None = None  # the last scan that told nothing new (see observe)

    @property
    def grid(self) -> OccupancyGrid:
        if self._grid is None:
            occ = self.prior.occupied.copy()
            if self.stamps:
                cells = np.array(list(self.stamps), dtype=np.int64)
                vals = np.array([s.occupied for s in self.stamps.values()], dtype=bool)
                occ[cells[:, 0], cells[:, 1]] = vals
            self._grid = self.prior.with_occupied(occ)
        return self._grid

    @property
    def known(self) -> np.ndarray:
        """Where a record is held (read only): the cells `grid` shows as seen, not as prior."""
        view = self._known.view()
        view.setflags(write=False)
        return view

    @property
    def digest(self) -> str:
        """Digest of the records held: equal digests, equal information. Each record's text
        is made as it arrives: the digest is asked for after every change, of thousands."""
        if self._digest is None:
            said = self._said
            self._digest = hashlib.blake2b(
                b"".join([said[c] for c in sorted(said)]), digest_size=8
            ).hexdigest()
        return self._digest

    def merge(
        self,
        records: Iterable[CellRecord],
        since: Mapping[int, float] | None = None,
        upto: Mapping[int, float] | None = None,
    ) -> list[CellRecord]:
        """Merge records; return those that changed what this node holds. `held` is a prefix
        (every record of an observer up to then is held), so a packet's records move it only
        where they join on: `since`, per observer, the time they start after, at or below what
        this node holds; and no farther than `upto`, the sender's own prefix. Records that
        leave a gap are merged all the same, and asked for again. Own records have neither."""
        changed: list[CellRecord] = []
        ny, nx = self.prior.shape
        before = dict(self.held) if since is not None else None
        for rec in records:
            r, c = int(rec[0]), int(rec[1])
            if not (0 <= r < ny and 0 <= c < nx):
                continue
            st = _stamp(rec)
            t, o = st.t, st.observer
            if before is None:
                t_held = t
            elif since.get(o, -1.0) <= before.get(o, -1.0):  # joins on what this node holds
                t_held = t if upto is None else min(t, upto.get(o, -1.0))
            else:
                t_held = -1.0  # a gap before it: not held yet
            if t_held > self.held.get(o, -1.0):
                self.held[o] = t_held
            old = self.stamps.get((r, c))
            if old is None or st > old:
                if old is None:
                    self._known[r, c] = True
                if old is None and self._watch[r, c]:
                    self._watch[r, c] = False  # confirmed: no need to record it again
                    self._watch_centres = None
                self.stamps[(r, c)] = st
                self._said[(r, c)] = f"{r},{c},{int(st.occupied)},{st.t!r},{o};".encode()
                # kept by time: newer_than reads them newest first, and stops at the horizon
                bisect.insort(self._by_observer.setdefault(o, []), (t, (r, c)))
                changed.append((r, c, st.occupied, st.t, st.observer))
        if changed:
            self._grid = None
            self._digest = None
        return changed

    def newer_than(self, held: Mapping[int, float]) -> list[CellRecord]:
        """The records a node holding version vector `held` may lack."""
        out: dict[Cell, Stamp] = {}
        for o, entries in self._by_observer.items():
            if self.held.get(o, -1.0) <= held.get(o, -1.0):
                continue
            horizon = held.get(o, -1.0)
            for t, cell in reversed(entries):
                if t <= horizon:
                    break
                out[cell] = self.stamps[cell]
        return as_records(out)

    def observe(self, x: float, y: float, ranges: np.ndarray, range_max: float, t: float, me: int):
        """Turn a scan into records for the cells that differ from the current belief.

        A beam whose range on the believed map equals the measured one saw nothing new, so
        only the beams that disagree are examined cell by cell. A robot standing still sees
        the same scan tick after tick: one that told nothing new once tells nothing again
        while the records held are the same (they decide the map and the cells watched).
        """
        quiet = (x, y, range_max, np.asarray(ranges, dtype=np.float32).tobytes(), self.digest)
        if quiet == self._quiet:
            return []
        out = self._observe(x, y, ranges, range_max, t, me)
        self._quiet = quiet if not out and self.digest == quiet[-1] else None
        return out

    def _observe(self, x: float, y: float, ranges: np.ndarray, range_max: float, t: float, me: int):
        expected = cast(self.grid, x, y, len(ranges), range_max)
        differ = expected != np.asarray(ranges, dtype=np.float32)
        if not differ.any():
            return self.confirm(x, y, ranges, range_max, t, me)
        (fr, fc), (hr, hc) = seen_cells(self.prior, x, y, ranges, range_max, differ)
        occ = self.grid.occupied
        wrong_free = occ[fr, fc]  # seen free, believed occupied
        wrong_occ = ~occ[hr, hc]  # seen occupied, believed free
        recs: list[CellRecord] = []
        if wrong_free.any():
            cells = np.unique(np.stack([fr[wrong_free], fc[wrong_free]], axis=1), axis=0)
            recs += [(int(r), int(c), False, t, me) for r, c in cells]
        if wrong_occ.any():
            cells = np.unique(np.stack([hr[wrong_occ], hc[wrong_occ]], axis=1), axis=0)
            recs += [(int(r), int(c), True, t, me) for r, c in cells]
        return self.merge(recs) + self.confirm(x, y, ranges, range_max, t, me)

    def _pending_centres(self) -> None:
        """Keep only the watched cells still unconfirmed, and their centres: a scan reads them
        at every tick, and they change only when a record confirms one."""
        cells = self._watch_cells
        cells = self._watch_cells = cells[self._watch[cells[:, 0], cells[:, 1]]]
        g = self.prior
        self._watch_centres = (
            g.origin[0] + (cells[:, 1] + 0.5) * g.resolution,
            g.origin[1] + (cells[:, 0] + 0.5) * g.resolution,
        )

    def confirm(self, x: float, y: float, ranges: np.ndarray, range_max: float, t: float, me: int):
        """Records for the watched cells a scan saw, whatever the belief says of them.

        Only the beams pointing at a watched cell in range, and reaching it, are examined:
        every point of a cell is within res / sqrt(2) of its centre, so a beam that stops
        more than res short of the centre never enters it."""
        if self._watch_centres is None:
            self._pending_centres()
        if not self._watch_cells.size:
            return []
        g = self.prior
        res = g.resolution
        cx, cy = self._watch_centres[0] - x, self._watch_centres[1] - y
        d = np.hypot(cx, cy)
        near = d <= range_max + res
        if not near.any():
            return []
        n = len(ranges)
        inc = angle_increment(n)
        centre = np.rint((np.arctan2(cy[near], cx[near]) - angle_min(n)) / inc).astype(np.int64)
        half = np.ceil(res / np.maximum(d[near], res) / inc).astype(np.int64) + 1
        # every (cell, beam) pair at once: beams centre - half .. centre + half of each cell
        reps = 2 * half + 1
        first = np.repeat(np.cumsum(reps) - reps, reps)
        beam = (np.repeat(centre - half, reps) + np.arange(int(reps.sum())) - first) % n
        reaches = np.asarray(ranges, dtype=np.float64)[beam] >= np.repeat(d[near] - res, reps)
        beams = np.zeros(n, dtype=bool)
        beams[beam[reaches]] = True
        if not beams.any():
            return []
        (fr, fc), (hr, hc) = seen_cells(g, x, y, ranges, range_max, beams)
        w = self._watch
        recs: list[CellRecord] = []
        free = w[fr, fc]
        if free.any():
            seen = np.unique(np.stack([fr[free], fc[free]], axis=1), axis=0)
            recs += [(int(r), int(c), False, t, me) for r, c in seen]
        hit = w[hr, hc]
        if hit.any():
            seen = np.unique(np.stack([hr[hit], hc[hit]], axis=1), axis=0)
            recs += [(int(r), int(c), True, t, me) for r, c in seen]
        return self.merge(recs)
