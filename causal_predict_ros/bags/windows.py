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
from collections import deque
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
        self.points: deque[tuple[float, dict[int, np.ndarray]]] = deque(maxlen=N_FRAMES)  # recent grid points
        self.next_point = 0          # index of the next grid point to read
        self.accepted = self.refused = 0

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
        if history.resets != resets or self.t0 is None:     # a start, or time jumped: windows do not span it
            first = min(track[0][0] for track in history.tracks.values()) if history.tracks else float(stamp)
            self.t0 = first if self.phase is None else \
                self.phase + math.ceil((first - self.phase) / FRAME_DT - 1e-6) * FRAME_DT
            self.points.clear()
            self.next_point = 0
        assert history.newest is not None
        done = []
        while (t := self.t0 + self.next_point * FRAME_DT) + history.max_gap <= history.newest:
            ids_now = np.array(sorted(history.tracks), np.int64)
            at = history.resample(ids_now, t, 1)[:, 0]
            seen = np.isfinite(at).all(-1)
            self.points.append((t, dict(zip(ids_now[seen].tolist(), at[seen]))))
            self.next_point += 1
            first = self.next_point - N_FRAMES             # the window these 20 points make
            if first >= 0 and first % self.stride == 0 and len(self.points) == N_FRAMES:
                done.append(self._window())
        return [w for w in done if w is not None]

    def _window(self) -> Window | None:
        ids = np.array(sorted(set().union(*(p for _, p in self.points))), np.int64)
        if not len(ids):
            return None
        traj = np.full((len(ids), N_FRAMES, 2), np.nan)
        row = {int(i): r for r, i in enumerate(ids)}
        for step, (_, positions) in enumerate(self.points):
            for i, p in positions.items():
                traj[row[i], step] = p
        return Window(self.points[OBS_FRAMES - 1][0], ids, traj)

