"""Track histories by id, resampled to the model's 0.4 s grid by header stamps.

The predictor node feeds every accepted tracks frame to :meth:`TrackHistory.update` and asks
:meth:`TrackHistory.window` for the model input at the newest stamp. Rules:
- positions are interpolated linearly between samples no more than ``max_gap`` apart; grid points
  inside a longer gap, or before a track's first sample, are NaN (the model handles partial histories);
- a track missing for longer than ``forget_after`` is forgotten, so an id that comes back later (or is
  reused by the tracker for someone else) starts a fresh history; at most ``max_tracks`` tracks are
  kept (the least recently seen go first), so a stream of fresh ids cannot grow memory without bound;
- a track keeps its samples of the last ``keep`` seconds, at most ``max_samples`` of them: stamped
  faster than max_samples / keep per second, it loses its older half when it has that many, so
  stamps cannot grow memory without bound either;
- a frame not after the newest is out of order and refused (:class:`StaleFrame`), histories untouched.
  Time really jumping back (a bag looping, a simulator restarting) looks the same at its first frame,
  so it is told apart by what follows: ``confirm_jump`` consecutive frames that continue an older
  timeline (each after the last by at most ``max_gap``, all older than the newest by more than
  ``reset_jump``) reset every history and are replayed into the fresh one. A single stray old frame,
  or old frames between current ones, never reset anything.
"""
from __future__ import annotations

import numpy as np

from ..constants import FRAME_DT as GRID
from ..constants import OBS_FRAMES as OBS
from ..errors import FrameError
from . import kernels

MAX_COORDINATE = 1e4   # m: a default bound on |x| and |y|; beyond it a number is not a position


class StaleFrame(FrameError):
    """A frame not after the newest one: dropped, the histories untouched."""


def check_frame(ids, positions, max_coordinate: float = MAX_COORDINATE) -> tuple[np.ndarray, np.ndarray]:
    """ids (n,) and positions (n, 2) as arrays; FrameError for NaN/inf, coordinates beyond
    ``max_coordinate`` metres, duplicate ids or bad shapes."""
    ids = np.asarray(ids).reshape(-1)
    positions = np.array(positions, dtype=np.float64)         # a copy: the caller may reuse its buffers
    if positions.shape != (len(ids), 2):
        raise FrameError(f"positions must be ({len(ids)}, 2), got {positions.shape}")
    ids = ids.astype(np.int64)
    fault = kernels.check(ids, positions, float(max_coordinate))
    if fault == kernels.NOT_FINITE:
        raise FrameError("non-finite position")
    if fault == kernels.TOO_FAR:
        raise FrameError(f"coordinate {np.abs(positions).max():.3g} m beyond the bound of {max_coordinate:g} m")
    if fault == kernels.DUPLICATE:
        raise FrameError("duplicate ids in one frame")
    return ids, positions


INITIAL_ROWS, INITIAL_SAMPLES = 64, 64     # grown by doubling when a crowd or a rate needs more
# Samples a track keeps at most: its last keep (4.2 s) up to 240 per second, and at least half as many
# (2.1 s) at any rate, so that memory is bounded (rows x MAX_SAMPLES) whatever the stamps.
MAX_SAMPLES = 1024


class TrackHistory:
    """The tracks' samples in arrays, a row per track, so that a frame's update and a grid's resampling
    are a few array operations whatever the number of agents (the node and ``bag convert`` run them on
    every frame)."""

    def __init__(self, max_gap: float = 1.0, forget_after: float = 2.0, reset_jump: float = 1.0,
                 keep: float = OBS * GRID + 1.0, confirm_jump: int = 3, max_tracks: int = 2000,
                 max_coordinate: float = MAX_COORDINATE, max_samples: int = MAX_SAMPLES):
        self.max_gap, self.forget_after, self.reset_jump, self.keep = max_gap, forget_after, reset_jump, keep
        self.max_samples = max(max_samples, 2 * INITIAL_SAMPLES)
        self.confirm_jump, self.max_tracks, self.max_coordinate = confirm_jump, max_tracks, max_coordinate
        self.resets = 0
        self.reset()

    def reset(self) -> None:
        self._id = np.zeros(INITIAL_ROWS, np.int64)                  # row -> track id (any int64)
        self._used = np.zeros(INITIAL_ROWS, bool)                    # rows holding a track
        self._t = np.full((INITIAL_ROWS, INITIAL_SAMPLES), np.inf)   # sample stamps, oldest first, inf after
        self._xy = np.zeros((INITIAL_ROWS, INITIAL_SAMPLES, 2))
        self._count = np.zeros(INITIAL_ROWS, np.int64)               # samples stored in each row
        self._last = np.full(INITIAL_ROWS, np.inf)                   # each track's newest stamp; inf: free
        self._index_ids = np.zeros(0, np.int64)                      # the rows in use, by ascending id
        self._index_rows = np.zeros(0, np.int64)
        self.newest: float | None = None
        self.newest_ids = np.zeros(0, np.int64)
        self.jump: list[tuple[float, np.ndarray, np.ndarray]] = []   # frames of an older timeline, unconfirmed

    def __len__(self) -> int:
        return len(self._index_ids)

    def ids(self) -> np.ndarray:
        """The ids of every track remembered, ascending."""
        return self._index_ids.copy()

    def _rows_of(self, ids: np.ndarray) -> np.ndarray:
        rows = np.empty(len(ids), np.int64)
        kernels.lookup(self._index_ids, self._index_rows, ids, rows)
        return rows

    def _reindex(self) -> None:
        used = np.flatnonzero(self._used)
        order = np.argsort(self._id[used])
        self._index_ids, self._index_rows = self._id[used][order], used[order]

    def samples(self, i: int) -> np.ndarray:
        """(k, 3) rows of (stamp, x, y) that track ``i`` keeps (none older than ``keep`` before its newest);
        empty for an id without a track."""
        row = int(self._rows_of(np.array([i], np.int64))[0])
        if row < 0:
            return np.zeros((0, 3))
        kept = slice(int(self._first_kept(np.array([row]))[0]), int(self._count[row]))
        return np.column_stack([self._t[row, kept], self._xy[row, kept]])

    def oldest_stamp(self) -> float | None:
        """The oldest sample any track keeps (None without tracks)."""
        rows = np.flatnonzero(self._used)
        return float(self._t[rows, self._first_kept(rows)].min()) if len(rows) else None

    def _first_kept(self, rows: np.ndarray) -> np.ndarray:
        """Per row, the index of its first sample no older than ``keep`` before the track's newest: the
        older ones are dropped lazily, when a row runs out of room."""
        return (self._t[rows] < (self._last[rows] - self.keep)[:, None]).sum(1)

    def update(self, stamp: float, ids, positions) -> None:
        """Add one frame (the agents seen at ``stamp``, seconds). Raises FrameError (StaleFrame for one
        out of order or far ahead), changing nothing but the record of a possible jump in time."""
        self.update_checked(stamp, *check_frame(ids, positions, self.max_coordinate))

    def update_checked(self, stamp: float, ids: np.ndarray, positions: np.ndarray) -> None:
        """:meth:`update` of a frame :func:`check_frame` already passed (the online path checks it before
        cutting it, and need not pay for the check twice)."""
        stamp = float(stamp)
        if self.newest is not None:
            if self.newest - self.reset_jump <= stamp <= self.newest:
                raise StaleFrame(f"stamp {stamp:.3f} s is not after the newest frame's {self.newest:.3f} s")
            # Far back, or so far ahead that every track would be forgotten: a stray frame, unless the
            # frames after it continue its timeline.
            if stamp < self.newest or stamp > self.newest + self.forget_after:
                if not self._jumped(stamp, ids, positions):
                    direction = "before" if stamp < self.newest else "ahead of"
                    raise StaleFrame(f"stamp {stamp:.3f} s is far {direction} the newest frame's {self.newest:.3f} s")
                frames = self.jump
                self.reset()
                self.resets += 1
                for frame in frames:
                    self._add(*frame)
                return
        self.jump = []                    # the current timeline goes on: the frames off it were strays
        self._add(stamp, ids, positions)

    def _jumped(self, stamp: float, ids, positions) -> bool:
        """Record a frame off the current timeline; True once ``confirm_jump`` of them in a row continue
        one other timeline."""
        last = self.jump[-1][0] if self.jump else None
        if last is None or not last < stamp <= last + self.max_gap:
            self.jump = []
        self.jump.append((stamp, ids, positions))
        return len(self.jump) >= self.confirm_jump

    def _add(self, stamp: float, ids: np.ndarray, positions: np.ndarray) -> None:
        # Tracks unseen for longer than forget_after are forgotten first, so that one of their ids in this
        # frame starts a fresh history.
        rows = np.empty(len(ids), np.int64)
        while (done := kernels.append(self._t, self._xy, self._count, self._last, self._index_ids, self._index_rows,
                                      ids, stamp, positions, rows, self.forget_after)) != kernels.APPENDED:
            if done == kernels.STALE:
                self._forget(np.flatnonzero(stamp - self._last > self.forget_after))
            elif done == kernels.NEW_IDS:
                self._new_rows(ids[rows < 0])
            else:
                self._make_room()
        if len(self) > self.max_tracks:      # the least recently seen go, never this frame's agents
            others = np.flatnonzero(self._last < stamp)              # in use and not in this frame
            oldest = others[np.lexsort((self._id[others], self._last[others]))]
            self._forget(oldest[:len(self) - self.max_tracks])
        self.newest, self.newest_ids = stamp, ids

    def _forget(self, rows: np.ndarray) -> None:
        self._used[rows], self._count[rows], self._last[rows] = False, 0, np.inf
        self._t[rows] = np.inf
        self._reindex()

    def _new_rows(self, ids: np.ndarray) -> None:
        """Rows for tracks ``ids``, which have none."""
        free = np.flatnonzero(~self._used)
        if len(free) < len(ids):                  # double the rows
            n = len(self._id)
            grow = max(n, len(ids) - len(free))
            self._id = np.r_[self._id, np.zeros(grow, np.int64)]
            self._used = np.r_[self._used, np.zeros(grow, bool)]
            self._t = np.vstack([self._t, np.full((grow, self._t.shape[1]), np.inf)])
            self._xy = np.vstack([self._xy, np.zeros((grow,) + self._xy.shape[1:])])
            self._count = np.r_[self._count, np.zeros(grow, np.int64)]
            self._last = np.r_[self._last, np.full(grow, np.inf)]
            free = np.flatnonzero(~self._used)
        self._id[free[:len(ids)]], self._used[free[:len(ids)]] = ids, True
        self._reindex()

    def _make_room(self) -> None:
        """Rebuild the arrays to fit what they hold, with room to double: the rows in use, each with its
        samples of the last ``keep`` seconds. A track that has ``max_samples`` of them (stamped more than
        max_samples / keep per second) loses the older half. Runs once per many frames, whatever the rate,
        and memory follows the crowd and the rate down as well as up."""
        used = np.flatnonzero(self._used)
        first = self._first_kept(used)
        count = self._count[used] - first
        full = count >= self.max_samples
        first[full] += count[full] - self.max_samples // 2
        count[full] = self.max_samples // 2
        room = 1 << int(2 * count.max(initial=0) + 1).bit_length()      # a power of 2 above twice the most kept
        width = min(self.max_samples, max(INITIAL_SAMPLES, room))
        rows = max(INITIAL_ROWS, 2 * len(used))
        take = np.minimum(first[:, None] + np.arange(width), self._t.shape[1] - 1)
        kept = np.arange(width) < count[:, None]
        t, xy = np.full((rows, width), np.inf), np.zeros((rows, width, 2))
        t[:len(used)] = np.where(kept, np.take_along_axis(self._t[used], take, 1), np.inf)
        xy[:len(used)] = np.take_along_axis(self._xy[used], take[..., None], 1)
        self._t, self._xy = t, xy
        self._id, self._used = np.r_[self._id[used], np.zeros(rows - len(used), np.int64)], np.arange(rows) < len(used)
        self._count, self._last = np.r_[count, np.zeros(rows - len(used), np.int64)], \
            np.r_[self._last[used], np.full(rows - len(used), np.inf)]
        self._reindex()

    def window(self) -> tuple[np.ndarray, np.ndarray]:
        """ids (n,) of the newest frame's agents and their histories (n, 8, 2) on the 0.4 s grid ending at
        the newest stamp, NaN where not observed."""
        if not len(self.newest_ids):
            return self.newest_ids.copy(), np.full((0, OBS, 2), np.nan)
        assert self.newest is not None          # set by the frame that set newest_ids
        return self.newest_ids.copy(), self.resample(self.newest_ids, self.newest, OBS)

    def resample(self, ids, end: float, steps: int) -> np.ndarray:
        """Positions (n, steps, 2) of the tracks ``ids`` on the 0.4 s grid of ``steps`` points ending at
        ``end``, by the rules above; NaN for an id without a track. ``window`` is this at the newest stamp;
        ``bag convert`` asks for past grids too. Linear interpolation as ``np.interp`` computes it, between
        the two samples around each grid point (the first and last samples hold within 1 µs of the ends)."""
        rows = self._rows_of(np.array(ids, np.int64).reshape(-1))          # writable, as the kernels take it
        grid = end - GRID * np.arange(steps - 1, -1, -1)
        out = np.full((len(rows), steps, 2), np.nan)
        kernels.resample(self._t, self._xy, self._count, self._last, rows, grid, self.keep, self.max_gap, out)
        return out


class Associator:
    """Ids for anonymous detections (PoseArray): greedy nearest match to each track's predicted position.

    At most ``max_tracks`` tracks are remembered (the least recently seen go first); a track last seen
    after the frame's stamp (time went back) is forgotten like one unseen for ``forget_after``."""

    def __init__(self, gate: float = 1.0, forget_after: float = 2.0, max_tracks: int = 2000):
        self.gate, self.forget_after, self.max_tracks = gate, forget_after, max_tracks
        self.pos = np.zeros((0, 2))
        self.vel = np.zeros((0, 2))
        self.ids = np.zeros(0, np.int64)
        self.stamp = np.zeros(0)
        self.next_id = 1

    def assign(self, stamp: float, positions: np.ndarray) -> np.ndarray:
        """Ids (n,) for the detections (n, 2) seen at ``stamp``: matched tracks keep theirs, others get new."""
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        alive = (self.stamp <= stamp) & (stamp - self.stamp <= self.forget_after)
        pos, vel, ids, seen = self.pos[alive], self.vel[alive], self.ids[alive], self.stamp[alive]
        predicted = pos + vel * np.clip(stamp - seen, 0, None)[:, None]
        cost = np.linalg.norm(positions[:, None] - predicted[None], axis=-1)     # (detections, tracks)
        track_of = np.full(len(positions), -1)
        taken = np.zeros(len(ids), bool)
        for flat in np.argsort(cost, axis=None):
            d, t = np.unravel_index(flat, cost.shape)
            if cost[d, t] > self.gate:
                break
            if track_of[d] < 0 and not taken[t]:
                track_of[d], taken[t] = t, True
        out = np.where(track_of >= 0, ids[np.maximum(track_of, 0)] if len(ids) else 0, -1)
        fresh = out < 0
        out[fresh] = self.next_id + np.arange(fresh.sum())
        self.next_id += int(fresh.sum())
        matched = track_of >= 0
        new_vel = np.zeros_like(positions)
        t = track_of[matched]
        new_vel[matched] = (positions[matched] - pos[t]) / np.maximum(stamp - seen[t], 1e-3)[:, None]
        rest = ~taken
        self.pos = np.concatenate([pos[rest], positions])
        self.vel = np.concatenate([vel[rest], new_vel])
        self.ids = np.concatenate([ids[rest], out])
        self.stamp = np.concatenate([seen[rest], np.full(len(positions), float(stamp))])
        if len(self.ids) > self.max_tracks:
            keep = np.sort(np.argsort(-self.stamp, kind="stable")[:self.max_tracks])
            self.pos, self.vel, self.ids, self.stamp = self.pos[keep], self.vel[keep], self.ids[keep], self.stamp[keep]
        return out

    def snapshot(self) -> tuple:
        """The state :meth:`restore` goes back to (assign replaces the arrays, it never writes into them)."""
        return self.pos, self.vel, self.ids, self.stamp, self.next_id

    def restore(self, state: tuple) -> None:
        self.pos, self.vel, self.ids, self.stamp, self.next_id = state
