"""Track histories by id, resampled to the model's 0.4 s grid by header stamps.

The predictor node feeds every accepted tracks frame to :meth:`TrackHistory.update` and asks
:meth:`TrackHistory.window` for the model input at the newest stamp. Rules:
- positions are interpolated linearly between samples no more than ``max_gap`` apart; grid points
  inside a longer gap, or before a track's first sample, are NaN (the model handles partial histories);
- a track missing for longer than ``forget_after`` is forgotten, so an id that comes back later (or is
  reused by the tracker for someone else) starts a fresh history;
- a stamp older than the newest by more than ``reset_jump`` means time jumped backwards (a bag
  looping, a simulator restarting): everything is reset. A smaller step back is an out-of-order frame,
  which :meth:`update` refuses (FrameError).
"""
from __future__ import annotations

from collections import deque

import numpy as np

from ..model.autobots import OBS

GRID = 0.4  # s between the model's observed steps


class FrameError(ValueError):
    """A tracks frame that cannot be used (the node counts it as rejected)."""


def check_frame(ids, positions) -> tuple[np.ndarray, np.ndarray]:
    """ids (n,) and positions (n, 2) as arrays; FrameError for NaN/inf, duplicate ids or bad shapes."""
    ids = np.asarray(ids).reshape(-1)
    positions = np.asarray(positions, dtype=np.float64)
    if positions.shape != (len(ids), 2):
        raise FrameError(f"positions must be ({len(ids)}, 2), got {positions.shape}")
    if not np.isfinite(positions).all():
        raise FrameError("non-finite position")
    if len(np.unique(ids)) != len(ids):
        raise FrameError("duplicate ids in one frame")
    return ids.astype(np.int64), positions


class TrackHistory:
    def __init__(self, max_gap: float = 1.0, forget_after: float = 2.0, reset_jump: float = 1.0,
                 keep: float = OBS * GRID + 1.0):
        self.max_gap, self.forget_after, self.reset_jump, self.keep = max_gap, forget_after, reset_jump, keep
        self.tracks: dict[int, deque] = {}
        self.last_seen: dict[int, float] = {}
        self.newest: float | None = None
        self.newest_ids = np.zeros(0, np.int64)
        self.resets = 0

    def reset(self) -> None:
        self.tracks.clear()
        self.last_seen.clear()
        self.newest = None
        self.newest_ids = np.zeros(0, np.int64)

    def update(self, stamp: float, ids, positions) -> None:
        """Add one frame (the agents seen at ``stamp``, seconds). Raises FrameError, changing nothing."""
        ids, positions = check_frame(ids, positions)
        if self.newest is not None and stamp <= self.newest:
            if stamp < self.newest - self.reset_jump:
                self.reset()
                self.resets += 1
            else:
                raise FrameError(f"stamp {stamp:.3f} s is not after the previous frame's {self.newest:.3f} s")
        for i, p in zip(ids.tolist(), positions):
            if i in self.last_seen and stamp - self.last_seen[i] > self.forget_after:
                del self.tracks[i]
            track = self.tracks.setdefault(i, deque())
            track.append((stamp, p[0], p[1]))
            while track and track[0][0] < stamp - self.keep:
                track.popleft()
            self.last_seen[i] = stamp
        for i in [i for i, t in self.last_seen.items() if stamp - t > self.forget_after]:
            del self.tracks[i], self.last_seen[i]
        self.newest, self.newest_ids = stamp, ids

    def window(self) -> tuple[np.ndarray, np.ndarray]:
        """ids (n,) of the newest frame's agents and their histories (n, 8, 2) on the 0.4 s grid ending at
        the newest stamp, NaN where not observed."""
        n = len(self.newest_ids)
        hist = np.full((n, OBS, 2), np.nan)
        if n == 0:
            return self.newest_ids.copy(), hist
        grid = self.newest - GRID * np.arange(OBS - 1, -1, -1)
        for row, i in enumerate(self.newest_ids.tolist()):
            s = np.array(self.tracks[i])                      # (k, 3): t, x, y
            t = s[:, 0]
            k = np.clip(np.searchsorted(t, grid), 1, max(len(t) - 1, 1))
            inside = (grid >= t[0] - 1e-6) & (grid <= t[-1] + 1e-6)
            if len(t) > 1:
                inside &= (t[k] - t[k - 1]) <= self.max_gap + 1e-9
            hist[row, :, 0] = np.interp(grid, t, s[:, 1])
            hist[row, :, 1] = np.interp(grid, t, s[:, 2])
            hist[row, ~inside] = np.nan
        return self.newest_ids.copy(), hist


class Associator:
    """Ids for anonymous detections (PoseArray): greedy nearest match to each track's predicted position."""

    def __init__(self, gate: float = 1.0, forget_after: float = 2.0):
        self.gate, self.forget_after = gate, forget_after
        self.pos = np.zeros((0, 2))
        self.vel = np.zeros((0, 2))
        self.ids = np.zeros(0, np.int64)
        self.stamp = np.zeros(0)
        self.next_id = 1

    def assign(self, stamp: float, positions: np.ndarray) -> np.ndarray:
        """Ids (n,) for the detections (n, 2) seen at ``stamp``: matched tracks keep theirs, others get new."""
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        alive = stamp - self.stamp <= self.forget_after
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
        return out
