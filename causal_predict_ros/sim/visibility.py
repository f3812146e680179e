"""The simulator's visibility-filtered neighbour rule applied to observed tracks (0.4 s frames).

The kernel applies the rule every 0.02 s step; from tracks we only have the sampled frames, so here
"seen in the last 1.6 s" means seen at one of the last four frames. Used to split causal neighbours
into direct and indirect from the observed history alone (the predictor's online categories).
"""
from __future__ import annotations

import numpy as np

from ..constants import FRAME_DT
from .params import SimParams


def neighbour_sets(traj: np.ndarray, p: SimParams = SimParams(), frame_dt: float = FRAME_DT) -> np.ndarray:
    """(N, T, N) bool: j in i's neighbour set at frame t. traj (N, T, 2), NaN where not observed."""
    N, T, _ = traj.shape
    valid = np.isfinite(traj).all(-1)
    vel = np.full_like(traj, np.nan)
    vel[:, 1:] = (traj[:, 1:] - traj[:, :-1]) / frame_dt
    vel[:, 0] = vel[:, 1] if T > 1 else 0.0
    vel = np.nan_to_num(vel)
    rel = traj[None, :, :, :] - traj[:, None, :, :]               # [i, j, t] = p_j - p_i
    rel = np.moveaxis(rel, 2, 1)                                    # (i, t, j, 2)
    dist = np.linalg.norm(rel, axis=-1)
    both = valid[:, :, None] & np.moveaxis(valid, 0, 1)[None]        # (i, t, j)
    speed = np.linalg.norm(vel, axis=-1)[:, :, None]
    ahead = np.einsum("itjx,itx->itj", np.nan_to_num(rel), vel)
    cos_half = np.cos(np.deg2rad(p.fov_deg / 2.0))
    in_range = both & (dist < p.neighbor_dist)
    seen = in_range & ((speed == 0) | (dist < p.near_radius) | (ahead >= cos_half * dist * speed))
    seen[np.arange(N), :, np.arange(N)] = False                    # nobody is their own neighbour
    window = max(1, int(round(p.visibility_window * p.dt / frame_dt)))
    recent = np.zeros_like(seen)
    for lag in range(window):
        recent[:, lag:] |= seen[:, :T - lag]
    candidate = recent & in_range
    # Nearest max_neighbors among the candidates.
    d = np.where(candidate, dist, np.inf)
    rank = np.argsort(np.argsort(d, axis=-1, kind="stable"), axis=-1, kind="stable")
    return candidate & (rank < p.max_neighbors)
