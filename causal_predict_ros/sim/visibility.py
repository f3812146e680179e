"""The simulator's visibility-filtered neighbour rule applied to observed tracks (0.4 s frames).

The kernel applies the rule every 0.02 s step; from tracks we only have the sampled frames, so here
"seen in the last 1.6 s" means seen at one of the last four frames. Used to split causal neighbours
into direct and indirect from the observed history alone (the predictor's online categories).
"""
from __future__ import annotations

import numpy as np

from ..constants import FRAME_DT
from .params import SimParams


def seen(traj: np.ndarray, p: SimParams = SimParams(), frame_dt: float = FRAME_DT) -> np.ndarray:
    """(..., N, T, N) bool: j in i's field of view and range at frame t, by the simulator's rule, for
    trajectories (..., N, T, 2), NaN where not observed (velocities from consecutive frames; the first
    frame takes the second's)."""
    return _sightings(traj, p, frame_dt)[0]


def _sightings(traj: np.ndarray, p: SimParams, frame_dt: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`seen`, and the distances (..., N, T, N) [i, t, j] it was decided on (NaN where either is
    unobserved)."""
    N, T = traj.shape[-3:-1]
    valid = np.isfinite(traj).all(-1)                               # (..., N, T)
    vel = np.full_like(traj, np.nan)
    vel[..., 1:, :] = (traj[..., 1:, :] - traj[..., :-1, :]) / frame_dt
    vel[..., 0, :] = vel[..., 1, :] if T > 1 else 0.0
    vel = np.nan_to_num(vel)
    rel = np.swapaxes(traj[..., None, :, :, :] - traj[..., :, None, :, :], -3, -2)   # [i, t, j] = p_j - p_i
    dist = np.linalg.norm(rel, axis=-1)
    both = valid[..., :, :, None] & np.swapaxes(valid, -1, -2)[..., None, :, :]      # (..., i, t, j)
    speed = np.linalg.norm(vel, axis=-1)[..., None]
    ahead = np.einsum("...itjx,...itx->...itj", np.nan_to_num(rel), vel)
    cos_half = np.cos(np.deg2rad(p.fov_deg / 2.0))
    out = both & (dist < p.neighbor_dist) & ((speed == 0) | (dist < p.near_radius) | (ahead >= cos_half * dist * speed))
    out[..., np.arange(N), :, np.arange(N)] = False                 # nobody is their own neighbour
    return out, dist


def memory_frames(p: SimParams = SimParams(), frame_dt: float = FRAME_DT) -> int:
    """How many sampled frames a sighting counts for: the simulator's 1.6 s, at least one."""
    return max(1, int(round(p.visibility_window * p.dt / frame_dt)))


def neighbour_sets(traj: np.ndarray, p: SimParams = SimParams(), frame_dt: float = FRAME_DT) -> np.ndarray:
    """(..., N, T, N) bool: j in i's neighbour set at frame t. traj (..., N, T, 2), NaN where not observed."""
    T = traj.shape[-2]
    now, dist = _sightings(traj, p, frame_dt)
    in_range = dist < p.neighbor_dist                               # False where NaN: unobserved
    recent = np.zeros_like(now)
    for lag in range(memory_frames(p, frame_dt)):
        recent[..., lag:, :] |= now[..., :T - lag, :]
    candidate = recent & in_range
    # Nearest max_neighbors among the candidates.
    d = np.where(candidate, dist, np.inf)
    rank = np.argsort(np.argsort(d, axis=-1, kind="stable"), axis=-1, kind="stable")
    return candidate & (rank < p.max_neighbors)
