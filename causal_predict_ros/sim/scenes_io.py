"""Reading and checking the scene files of ``causal-predict sim run`` (keys in docs/interfaces.md, "sim run")."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SceneFileError
from ..files import read_npz


def load_scenes(path: Path) -> dict:
    """positions, velocities, goals (S, N, 2), present (S, N) bool, leader (S, N) int64."""
    path = Path(path)
    if not path.is_file():
        raise SceneFileError(f"{path}: no such file")
    arrays = read_npz(path, SceneFileError)
    missing = [k for k in ("positions", "velocities", "goals", "present") if k not in arrays]
    if missing:
        raise SceneFileError(f"{path}: missing key(s) {', '.join(missing)}")
    pos = arrays["positions"]
    if pos.ndim != 3 or pos.shape[-1] != 2:
        raise SceneFileError(f"{path}: positions must have shape (S, N, 2), got {pos.shape}")
    S, N, _ = pos.shape
    for key in ("velocities", "goals"):
        if arrays[key].shape != pos.shape:
            raise SceneFileError(f"{path}: {key} must have shape {pos.shape} like positions, "
                                 f"got {arrays[key].shape}")
    if arrays["present"].shape != (S, N):
        raise SceneFileError(f"{path}: present must have shape ({S}, {N}), got {arrays['present'].shape}")
    if arrays["present"].dtype != bool:
        raise SceneFileError(f"{path}: present must be boolean, got {arrays['present'].dtype}")
    present = arrays["present"]
    if not present.any():
        raise SceneFileError(f"{path}: no agents (present is False everywhere)")
    for key in ("positions", "velocities", "goals"):
        a = arrays[key]
        if not np.issubdtype(a.dtype, np.floating) and not np.issubdtype(a.dtype, np.integer):
            raise SceneFileError(f"{path}: {key} must be numeric, got {a.dtype}")
        bad = ~np.isfinite(a[present]).all(-1)
        if bad.any():
            s, i = np.argwhere(present)[np.flatnonzero(bad)[0]]
            raise SceneFileError(f"{path}: {key} not finite for present agent {i} of scene {s}")
    leader = arrays.get("leader", np.full((S, N), -1, np.int64))
    if leader.shape != (S, N) or not np.issubdtype(leader.dtype, np.integer):
        raise SceneFileError(f"{path}: leader must be an integer array of shape ({S}, {N})")
    lead_ok = (leader == -1) | ((leader >= 0) & (leader < N))
    if not lead_ok.all():
        raise SceneFileError(f"{path}: leader values must be -1 or a slot index below {N}")
    s_idx, i_idx = np.nonzero(present & (leader >= 0))
    absent = ~present[s_idx, leader[s_idx, i_idx]] | (leader[s_idx, i_idx] == i_idx)
    if absent.any():
        s, i = s_idx[absent][0], i_idx[absent][0]
        raise SceneFileError(f"{path}: agent {i} of scene {s} follows slot {leader[s, i]}, "
                             "which is empty or itself")
    return {"positions": pos.astype(np.float64), "velocities": arrays["velocities"].astype(np.float64),
            "goals": arrays["goals"].astype(np.float64), "present": present, "leader": leader.astype(np.int64)}
