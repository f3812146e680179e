"""ETH-UCY files as forecasting windows, read straight from the text (no bag in between).

A window is 20 consecutive annotated frames of one segment of a file (8 observed, 12 ahead), stride 1,
stored exactly as ``bag convert`` stores a window (``bags.convert.window_arrays``): every pedestrian seen
at any of its frames, in id order, NaN where unseen, and which of them are complete (seen at all 20).
``bag from-ethucy`` + ``bag convert`` of the same file gives the same windows (a test checks it), so
either path feeds ``train`` and ``eval --data``.

The benchmark's protocol then keeps a window when it has at least 2 complete pedestrians, and scores the
complete ones (:func:`protocol`); neighbours seen only in part of the observed frames stay model input,
as they would for the predictor node.
"""
from __future__ import annotations

import numpy as np

from ..constants import N_FRAMES, OBS_FRAMES
from .files import Scene, segments

MIN_COMPLETE = 2       # complete pedestrians a window needs under the benchmark's protocol


def scene_windows(scene: Scene, stamp_offset: float = 0.0) -> list[dict]:
    """Every window with at least one complete pedestrian, in time order. ``stamp`` is the annotation
    time (s) of the last observed frame plus ``stamp_offset``."""
    out: list[dict] = []
    times = scene.times
    for seg in segments(scene.frames):
        n_frames = seg.stop - seg.start
        if n_frames < N_FRAMES:
            continue
        ids = np.unique(np.concatenate(scene.ids[seg]))
        grid = np.full((len(ids), n_frames, 2), np.nan, np.float32)
        for k in range(n_frames):
            grid[np.searchsorted(ids, scene.ids[seg.start + k]), k] = scene.positions[seg.start + k]
        seen: np.ndarray = np.isfinite(grid[..., 0])
        for k in range(n_frames - N_FRAMES + 1):
            in_window = seen[:, k:k + N_FRAMES]
            complete = np.asarray(in_window.all(1))
            if not complete.any():
                continue
            keep = np.asarray(in_window.any(1))
            out.append({"trajectories": grid[keep, k:k + N_FRAMES], "present": in_window[keep, :OBS_FRAMES].any(1),
                        "complete": complete[keep], "ids": ids[keep],
                        "stamp": np.float64(times[seg.start + k + OBS_FRAMES - 1] + stamp_offset)})
    return out


def protocol(windows: list[dict]) -> list[dict]:
    """The windows the benchmark counts: those with at least MIN_COMPLETE complete pedestrians."""
    return [w for w in windows if int(w["complete"].sum()) >= MIN_COMPLETE]


def scored_tracks(windows: list[dict]) -> np.ndarray:
    """(A, 20, 2) the complete pedestrians' tracks of every window, in order: what the protocol scores."""
    return np.concatenate([w["trajectories"][w["complete"]] for w in windows]) if windows else \
        np.zeros((0, N_FRAMES, 2), np.float32)
