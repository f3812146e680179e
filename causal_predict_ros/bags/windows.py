"""Track frames in, forecasting windows out, through the predictor node's own history code.

Frames (header stamp, ids or None, positions) go through :meth:`OnlinePredictor.update` exactly as in
the node: the same checks, the same cut to ``max_agents``, the same PoseArray association, the same
out-of-order and time-jump rules. Every point of a 0.4 s grid is read from the histories by the node's
resampling rule (:meth:`TrackHistory.resample`) once the frames up to ``max_gap`` after it are in, so a
short gap is bridged as the node bridges it, and long before a track is forgotten. Window k is the 20
grid points from point k * stride (8 observed, 12 ahead); every agent seen at any of them is kept, NaN
where it was not observed. The grid starts at the first frame or, given a ``phase``, at the first
point after it of the grid through that stamp (ground truth labels that grid's points).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..constants import FRAME_DT, N_FRAMES, OBS_FRAMES
from ..errors import FrameError, UsageError
from ..tracking import kernels
from ..tracking.history import TrackHistory
from ..tracking.online import Limits, OnlinePredictor


@dataclass
class Window:
    end_of_past: float          # stamp of the last observed grid point (s)
    ids: np.ndarray             # (n,) agent ids
    trajectories: np.ndarray    # (n, 20, 2) float32: 8 observed, 12 future grid points; NaN where not observed


class GridPoints:
    """The last 20 grid points of every track, a row per track id (the 20 points are a ring, oldest first
    from ``count % 20``): each new point is one column written, each window a few array operations,
    however many agents there are (consecutive windows share 19 of their 20 points)."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.ids = np.zeros(64, np.int64)                       # row -> track id
        self.rows = 0                                          # rows in use
        self.index_ids, self.index_rows = np.zeros(0, np.int64), np.zeros(0, np.int64)   # by ascending id
        self.xy = np.full((64, N_FRAMES, 2), np.nan, np.float32)
        self.stamps = np.full(N_FRAMES, np.nan)
        self.count = 0                                         # points added since the reset

    def add(self, stamp: float, ids: np.ndarray, at: np.ndarray) -> None:
        """The point at ``stamp``: positions (n, 2) of the tracks ``ids``, NaN where a track has none."""
        rows = np.empty(len(ids), np.int64)
        kernels.lookup(self.index_ids, self.index_rows, ids, rows)
        if len(rows) and rows.min() < 0:
            rows = self._new_rows(ids, rows)
        point = self.count % N_FRAMES
        self.xy[:, point] = np.nan
        self.xy[rows, point] = at
        self.stamps[point] = stamp
        self.count += 1

    def _new_rows(self, ids: np.ndarray, rows: np.ndarray) -> np.ndarray:
        new = ids[rows < 0]
        if self.rows + len(new) > len(self.ids):
            # Keep the rows of tracks seen in the last 20 points, and room for as many again.
            seen = np.flatnonzero(np.isfinite(self.xy[:self.rows, :, 0]).any(1))
            size = 2 * (len(seen) + len(new)) + 64
            self.ids = np.r_[self.ids[seen], np.zeros(size - len(seen), np.int64)]
            self.xy = np.r_[self.xy[seen], np.full((size - len(seen), N_FRAMES, 2), np.nan, np.float32)]
            self.rows = len(seen)
            self._reindex()
            kernels.lookup(self.index_ids, self.index_rows, ids, rows)
            new = ids[rows < 0]
        self.ids[self.rows:self.rows + len(new)] = new
        self.rows += len(new)
        self._reindex()
        kernels.lookup(self.index_ids, self.index_rows, ids, rows)
        return rows

    def _reindex(self) -> None:
        self.index_rows = np.argsort(self.ids[:self.rows])
        self.index_ids = self.ids[self.index_rows]

    def window(self) -> Window | None:
        """The last 20 points as a window: every track seen at any of them, in id order."""
        seen = self.index_rows[np.isfinite(self.xy[self.index_rows, :, 0]).any(1)]     # in id order
        if not len(seen):
            return None
        oldest = self.count % N_FRAMES
        traj = self.xy[seen]
        if oldest:
            traj = np.concatenate([traj[:, oldest:], traj[:, :oldest]], 1)
        return Window(float(self.stamps[(oldest + OBS_FRAMES - 1) % N_FRAMES]), self.ids[seen], traj)


class WindowBuilder:
    def __init__(self, stride: int = 1, max_gap: float = 1.0, forget_after: float = 2.0,
                 limits: Limits = Limits(), phase: float | None = None):
        if stride < 1:
            raise UsageError(f"--stride must be at least 1, not {stride}")
        self.stride, self.phase = stride, phase
        history = TrackHistory(max_gap=max_gap, forget_after=forget_after, max_coordinate=limits.max_coordinate,
                               max_tracks=limits.max_tracks)
        self.online = OnlinePredictor(predictor=None, effects=False, history=history, limits=limits)
        self.t0: float | None = None
        self.points = GridPoints()
        self.accepted = self.refused = 0
        self.first, self.last = np.inf, -np.inf       # earliest and latest accepted stamps

    def add(self, stamp: float, ids, positions) -> list[Window]:
        """One frame; the windows it completes. A refused frame (the node would refuse it too) is counted."""
        history = self.online.history
        resets = history.resets
        # A frame more than max_gap after the newest bridges no gap before it, and one off the timeline may
        # start a new one (the history then resets): the grid points up to the newest are read from the
        # histories before the frame changes them, and added once it is accepted.
        newest = history.newest
        before = self._read_until(newest) if newest is not None and self.t0 is not None and (
            stamp > newest + min(history.max_gap, history.forget_after) or stamp < newest - history.reset_jump) \
            else []
        try:
            self.online.update(stamp, ids, positions)
        except FrameError:
            self.refused += 1
            return []
        self.accepted += 1
        if not self.first <= stamp <= self.last:
            self.first, self.last = min(self.first, stamp), max(self.last, stamp)
        done = [self._add(*point) for point in before]
        if history.resets != resets or self.t0 is None:     # a start, or time jumped: windows do not span it
            first = history.oldest_stamp()
            first = float(stamp) if first is None else first
            self.t0 = first if self.phase is None else \
                self.phase + math.ceil((first - self.phase) / FRAME_DT - 1e-6) * FRAME_DT
            self.points.reset()
        assert history.newest is not None
        done += [self._add(*point) for point in self._read_until(history.newest - history.max_gap)]
        return [w for w in done if w is not None]

    def finish(self) -> list[Window]:
        """The windows of the grid points after the last one a frame completed, up to the newest frame:
        no frame will come to bridge a gap there, so they are read as they are."""
        newest = self.online.history.newest
        if newest is None or self.t0 is None:
            return []
        return [w for w in (self._add(*point) for point in self._read_until(newest)) if w is not None]

    def _read_until(self, last: float) -> list[tuple[float, np.ndarray, np.ndarray]]:
        """(stamp, ids, positions) of the grid points not yet added, up to ``last`` (and 1 us after it)."""
        assert self.t0 is not None
        history = self.online.history
        points: list[tuple[float, np.ndarray, np.ndarray]] = []
        while (t := self.t0 + (self.points.count + len(points)) * FRAME_DT) <= last + 1e-6:
            ids_now = history.ids()
            points.append((t, ids_now, history.resample(ids_now, t, 1)[:, 0]))
        return points

    def _add(self, t: float, ids: np.ndarray, at: np.ndarray) -> Window | None:
        self.points.add(t, ids, at)
        first = self.points.count - N_FRAMES            # the window these 20 points make
        return self.points.window() if first >= 0 and first % self.stride == 0 else None
