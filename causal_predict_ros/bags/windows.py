"""Track frames in, forecasting windows out, through the predictor node's own history code.

Frames (header stamp, ids or None, positions) go through :class:`OnlinePredictor.add` exactly as in the
node: the same checks, the same cut to ``max_agents``, the same PoseArray association, the same
out-of-order and time-jump rules, the same resampling onto the 0.4 s grid. Windows are anchored on
that grid from the first accepted stamp: window k observes the 8 grid points ending at
``t0 + (7 + k * stride) * 0.4`` and looks 12 points ahead. Its observed part is read from the
histories as the node would see them at that time; its future, 12 steps (4.8 s) later. Every agent seen
at any of the 20 points is kept, NaN where it was not observed.
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..constants import FRAME_DT, N_FRAMES, OBS_FRAMES, PRED_FRAMES
from ..errors import FrameError
from ..tracking.history import TrackHistory
from ..tracking.online import Limits, OnlinePredictor


@dataclass
class Window:
    end_of_past: float          # stamp of the last observed grid point (s)
    ids: np.ndarray             # (n,) agent ids
    trajectories: np.ndarray    # (n, 20, 2): 8 observed, 12 future grid points; NaN where not observed


class WindowBuilder:
    def __init__(self, stride: int = 1, max_gap: float = 1.0, forget_after: float = 2.0,
                 limits: Limits = Limits()):
        if stride < 1:
            raise ValueError("stride must be at least 1")
        self.stride = stride
        # The node keeps 8 steps and a second; a window needs its 20.
        history = TrackHistory(max_gap=max_gap, forget_after=forget_after, keep=N_FRAMES * FRAME_DT + 1.0,
                               max_coordinate=limits.max_coordinate, max_tracks=10 * limits.max_agents)
        self.online = OnlinePredictor(predictor=None, effects=False, history=history, limits=limits)
        self.t0: float | None = None
        self.next_k = 0
        self.pending: list[tuple[float, np.ndarray, np.ndarray]] = []   # (end of past, ids, past) awaiting future
        self.accepted = self.refused = 0

    def add(self, stamp: float, ids, positions) -> list[Window]:
        """One frame; the windows it completes. A refused frame (the node would refuse it too) is counted."""
        resets = self.online.history.resets
        try:
            self.online.update(stamp, ids, positions)
        except FrameError:
            self.refused += 1
            return []
        self.accepted += 1
        history = self.online.history
        if history.resets != resets:          # time jumped: windows do not span it
            self.pending, self.t0, self.next_k = [], None, 0
        if self.t0 is None:
            self.t0 = history.newest
        assert history.newest is not None
        while (end := self._end_of_past(self.next_k)) <= history.newest:
            ids_now = np.array(sorted(history.tracks), np.int64)
            self.pending.append((end, ids_now, history.resample(ids_now, end, OBS_FRAMES)))
            self.next_k += 1
        done = []
        while self.pending and self.pending[0][0] + PRED_FRAMES * FRAME_DT <= history.newest + 1e-9:
            done.append(self._complete(*self.pending.pop(0)))
        return [w for w in done if w is not None]

    def _end_of_past(self, k: int) -> float:
        assert self.t0 is not None
        return self.t0 + (OBS_FRAMES - 1 + k * self.stride) * FRAME_DT

    def _complete(self, end: float, past_ids: np.ndarray, past: np.ndarray) -> Window | None:
        history = self.online.history
        ids = np.union1d(past_ids, np.array(sorted(history.tracks), np.int64))
        traj = np.full((len(ids), N_FRAMES, 2), np.nan)
        traj[np.searchsorted(ids, past_ids), :OBS_FRAMES] = past
        traj[:, OBS_FRAMES:] = history.resample(ids, end + PRED_FRAMES * FRAME_DT, PRED_FRAMES)
        seen = np.isfinite(traj).all(-1).any(-1)
        return Window(end, ids[seen], traj[seen]) if seen.any() else None


def windows(frames, stride: int = 1) -> Iterator[Window]:
    """Every window of a stream of (stamp, ids or None, positions) frames."""
    builder = WindowBuilder(stride)
    for frame in frames:
        yield from builder.add(*frame)
