"""Track histories by id, resampled to the model's 0.4 s grid by header stamps.

The predictor node feeds every accepted tracks frame to :meth:`TrackHistory.update` and asks
:meth:`TrackHistory.window` for the model input at the newest stamp. Rules:
- positions are interpolated linearly between samples no more than ``max_gap`` apart; grid points
  inside a longer gap, or before a track's first sample, are NaN (the model handles partial histories);
- a track missing for longer than ``forget_after`` is forgotten, so an id that comes back later (or is
  reused by the tracker for someone else) starts a fresh history; at most ``max_tracks`` tracks are
  kept (the least recently seen go first), so a stream of fresh ids cannot grow memory without bound;
- a frame not after the newest is out of order and refused (:class:`StaleFrame`), histories untouched.
  Time really jumping back (a bag looping, a simulator restarting) looks the same at its first frame,
  so it is told apart by what follows: ``confirm_jump`` consecutive frames that continue an older
  timeline (each after the last by at most ``max_gap``, all older than the newest by more than
  ``reset_jump``) reset every history and are replayed into the fresh one. A single stray old frame,
  or old frames between current ones, never reset anything.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from ..constants import FRAME_DT as GRID
from ..constants import OBS_FRAMES as OBS
from ..errors import FrameError

MAX_COORDINATE = 1e4   # m: a default bound on |x| and |y|; beyond it a number is not a position


class StaleFrame(FrameError):
    """A frame not after the newest one: dropped, the histories untouched."""


def check_frame(ids, positions, max_coordinate: float = MAX_COORDINATE) -> tuple[np.ndarray, np.ndarray]:
    """ids (n,) and positions (n, 2) as arrays; FrameError for NaN/inf, coordinates beyond
    ``max_coordinate`` metres, duplicate ids or bad shapes."""
    ids = np.asarray(ids).reshape(-1)
    positions = np.asarray(positions, dtype=np.float64)
    if positions.shape != (len(ids), 2):
        raise FrameError(f"positions must be ({len(ids)}, 2), got {positions.shape}")
    if not np.isfinite(positions).all():
        raise FrameError("non-finite position")
    if len(positions) and np.abs(positions).max() > max_coordinate:
        raise FrameError(f"coordinate {np.abs(positions).max():.3g} m beyond the bound of {max_coordinate:g} m")
    if len(np.unique(ids)) != len(ids):
        raise FrameError("duplicate ids in one frame")
    return ids.astype(np.int64), positions


class TrackHistory:
    def __init__(self, max_gap: float = 1.0, forget_after: float = 2.0, reset_jump: float = 1.0,
                 keep: float = OBS * GRID + 1.0, confirm_jump: int = 3, max_tracks: int = 2000,
                 max_coordinate: float = MAX_COORDINATE):
        self.max_gap, self.forget_after, self.reset_jump, self.keep = max_gap, forget_after, reset_jump, keep
        self.confirm_jump, self.max_tracks, self.max_coordinate = confirm_jump, max_tracks, max_coordinate
        self.tracks: dict[int, deque] = {}
        self.last_seen: dict[int, float] = {}
        self.newest: float | None = None
        self.newest_ids = np.zeros(0, np.int64)
        self.jump: list[tuple[float, np.ndarray, np.ndarray]] = []   # frames of an older timeline, unconfirmed
        self.resets = 0

    def reset(self) -> None:
        self.tracks.clear()
        self.last_seen.clear()
        self.newest = None
        self.newest_ids = np.zeros(0, np.int64)
        self.jump = []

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
        if len(self.tracks) > self.max_tracks:
            current = set(ids.tolist())
            by_age = sorted((t, i) for i, t in self.last_seen.items() if i not in current)
            for _, i in by_age[:len(self.tracks) - self.max_tracks]:
                del self.tracks[i], self.last_seen[i]
        self.newest, self.newest_ids = stamp, ids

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
        ``bag convert`` asks for past grids too."""
        out = np.full((len(ids), steps, 2), np.nan)
        grid = end - GRID * np.arange(steps - 1, -1, -1)
        for row, i in enumerate(np.asarray(ids).tolist()):
            track = self.tracks.get(i)
            if track is None or track[0][0] > grid[-1] + 1e-6 or track[-1][0] < grid[0] - 1e-6:
                continue                                      # no sample within the grid's span
            s = np.array(track)                               # (k, 3): t, x, y
            t = s[:, 0]
            k = np.minimum(np.maximum(np.searchsorted(t, grid), 1), max(len(t) - 1, 1))
            inside = (grid >= t[0] - 1e-6) & (grid <= t[-1] + 1e-6)
            if len(t) > 1:
                inside &= (t[k] - t[k - 1]) <= self.max_gap + 1e-9
            out[row, :, 0] = np.interp(grid, t, s[:, 1])
            out[row, :, 1] = np.interp(grid, t, s[:, 2])
            out[row, ~inside] = np.nan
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
