"""Scene filters (docs/reference.md, "Scene filters"): smooth trajectories, and an ego whose future is
worth predicting."""
from __future__ import annotations

import numpy as np

from ..constants import OBS_FRAMES

MAX_TURN = np.pi / 10        # rad between consecutive frame displacements
STATIC_STEP = 0.05           # m per frame: slower than this counts as standing (no heading to turn)
MIN_DEVIATION_SQ = 0.25      # m^2: the ego's future must leave its past's straight line by 0.5 m


def smooth(traj: np.ndarray, present: np.ndarray, which: str = "ego") -> np.ndarray:
    """(S,) True where no moving agent turns sharper than MAX_TURN between consecutive frames.

    ``which`` is "ego" (slot 0 only) or "all" (every present agent).
    """
    t = traj[:, :1] if which == "ego" else traj
    d = np.diff(t, axis=2)                                   # (S, n, F-1, 2)
    a, b = d[:, :, :-1], d[:, :, 1:]
    la, lb = np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)
    moving = (la > STATIC_STEP) & (lb > STATIC_STEP)
    cos = np.einsum("...k,...k->...", a, b) / np.where(moving, la * lb, 1.0)
    sharp = moving & (cos < np.cos(MAX_TURN))
    sharp &= (present[:, :1] if which == "ego" else present)[..., None]
    return ~sharp.any(axis=(1, 2))


def interesting(traj: np.ndarray, obs_frames: int = OBS_FRAMES) -> np.ndarray:
    """(S,) True where the ego's future deviates from a line fitted to its past by more than 0.5 m."""
    ego = traj[:, 0]                                          # (S, F, 2)
    F = ego.shape[1]
    t = np.arange(F, dtype=np.float64)
    A = np.stack([np.ones(obs_frames), t[:obs_frames]], axis=1)          # (obs, 2)
    coef = np.linalg.pinv(A) @ ego[:, :obs_frames]                       # (S, 2, 2)
    future = np.stack([np.ones(F - obs_frames), t[obs_frames:]], axis=1) @ coef
    dev = ((ego[:, obs_frames:] - future) ** 2).sum(-1)
    return dev.max(axis=1) > MIN_DEVIATION_SQ
