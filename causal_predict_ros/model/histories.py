"""The model's input check, free of torch: what the prior process (tracking/effects_process.py), which
loads no model, checks its histories with."""
from __future__ import annotations

import numpy as np

from ..constants import OBS_FRAMES


def check_history(history, batched: bool = False) -> np.ndarray:
    """A float64 copy of (N, 8, 2) histories, or (B, N, 8, 2) when batched; ValueError otherwise."""
    h = np.array(history, dtype=np.float64, copy=True)
    shape = "(B, N, 8, 2)" if batched else "(N, 8, 2)"
    if h.ndim != (4 if batched else 3) or h.shape[-2:] != (OBS_FRAMES, 2):
        raise ValueError(f"history must have shape {shape}, got {h.shape}")
    if np.isinf(h).any():
        raise ValueError("history contains inf values")
    return h
