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
from ..tracking.history import TrackHistory
from ..tracking.online import Limits, OnlinePredictor


@dataclass
class Window:
    end_of_past: float          # stamp of the last observed grid point (s)
    ids: np.ndarray             # (n,) agent ids
    trajectories: np.ndarray    # (n, 20, 2): 8 observed, 12 future grid points; NaN where not observed


class GridPoints:
    """The last 20 grid points of every track, a column per track id (rows are a ring, oldest first from
    ``count % 20``): each new point is one row written, each window a few array operations, however
    many agents there are (consecutive windows share 19 of their 20 points)."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.column: dict[int, int] = {}
        self.ids = np.full(64, -1, np.int64)                   # column -> track id; -1: unused so far
        self.xy = np.full((N_FRAMES, 64, 2), np.nan)
        self.stamps = np.full(N_FRAMES, np.nan)
        self.count = 0                                         # points added since the reset

    def add(self, stamp: float, ids: np.ndarray, at: np.ndarray) -> None:
        """The point at ``stamp``: positions (n, 2) of the tracks ``ids``, NaN where a track has none."""
        found = [self.column.get(i, -1) for i in ids.tolist()]
        if -1 in found:
            found = self._new_columns(ids.tolist())
        row = self.count % N_FRAMES
        self.xy[row] = np.nan
        self.xy[row, found] = at
        self.stamps[row] = stamp
        self.count += 1

    def _new_columns(self, ids: list[int]) -> list[int]:
        new = [i for i in ids if i not in self.column]
        if len(self.column) + len(new) > len(self.ids):
            # Keep the columns of tracks seen in the last 20 points, and room for as many again.
            seen = np.flatnonzero(np.isfinite(self.xy[..., 0]).any(0))
            size = 2 * (len(seen) + len(new)) + 64
            kept_ids, kept_xy = self.ids[seen], self.xy[:, seen]
            self.ids, self.xy = np.full(size, -1, np.int64), np.full((N_FRAMES, size, 2), np.nan)
            self.ids[:len(seen)], self.xy[:, :len(seen)] = kept_ids, kept_xy
            self.column = {i: c for c, i in enumerate(kept_ids.tolist())}
            new = [i for i in ids if i not in self.column]
        start = len(self.column)
        self.column.update((i, start + k) for k, i in enumerate(new))
        self.ids[start:start + len(new)] = new
        return [self.column[i] for i in ids]

    def window(self) -> Window | None:
        """The last 20 points as a window: every track seen at any of them, in id order."""
        order = (self.count + np.arange(N_FRAMES)) % N_FRAMES
        seen = np.flatnonzero(np.isfinite(self.xy[..., 0]).any(0))
        if not len(seen):
            return None
        seen = seen[np.argsort(self.ids[seen])]
        traj = self.xy[order][:, seen].transpose(1, 0, 2).copy()
        return Window(float(self.stamps[order[OBS_FRAMES - 1]]), self.ids[seen], traj)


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
        self.span = [np.inf, -np.inf]                 # earliest and latest accepted stamps
        self.agents: set[int] = set()                 # ids of the accepted frames

    def add(self, stamp: float, ids, positions) -> list[Window]:
        """One frame; the windows it completes. A refused frame (the node would refuse it too) is counted."""
        history = self.online.history
        resets = history.resets
        try:
            self.online.update(stamp, ids, positions)
        except FrameError:
            self.refused += 1
            return []
        self.accepted += 1
        self.span = [min(self.span[0], stamp), max(self.span[1], stamp)]
        self.agents.update(history.newest_ids.tolist())
        if history.resets != resets or self.t0 is None:     # a start, or time jumped: windows do not span it
            first = history.oldest_stamp()
            first = float(stamp) if first is None else first
            self.t0 = first if self.phase is None else \
                self.phase + math.ceil((first - self.phase) / FRAME_DT - 1e-6) * FRAME_DT
            self.points.reset()
        assert history.newest is not None
        done = []
        while (t := self.t0 + self.points.count * FRAME_DT) + history.max_gap <= history.newest:
            ids_now = history.ids()
            self.points.add(t, ids_now, history.resample(ids_now, t, 1)[:, 0])
            first = self.points.count - N_FRAMES            # the window these 20 points make
            if first >= 0 and first % self.stride == 0:
                done.append(self.points.window())
        return [w for w in done if w is not None]
