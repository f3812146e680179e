"""The crowd model's own guess at every removal's effect, from observed tracks alone: a prior for the
effect head (model/effect_head.py).

Goals, leaders and who saw whom are not observed, so each agent is placed at its last observed
position with its last observed velocity and heads for a point GOAL_AHEAD metres on along its observed
displacement (first to last observed step: an agent swerving now still shows where it was going). The
crowd is then rolled out PRED_FRAMES frames with and without each agent, by the rule the ground truth
uses (labels.present_removal), with coarser ORCA steps than the simulator's own (they cost half as
much and the guess was no worse: AUC 0.912 against 0.904 at full resolution on a present test set,
docs/notebook/2026-12-15-effect-head.md).
"""
from __future__ import annotations

import numpy as np

from ..constants import FRAME_DT, PRED_FRAMES
from .engine import Crowd
from .labels import present_removal
from .params import SimParams

GOAL_AHEAD = 10.0        # m
STEPS_PER_FRAME = 10     # ORCA steps per 0.4 s frame (the simulator takes 20)
PARAMS = SimParams(dt=FRAME_DT / STEPS_PER_FRAME, steps_per_frame=STEPS_PER_FRAME)


def _ahead(pos: np.ndarray, direction: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(direction, axis=-1, keepdims=True)
    return pos + np.where(length > 1e-3, direction / np.maximum(length, 1e-9) * GOAL_AHEAD, 0.0)


def prior_effects(history: np.ndarray, guesses: int = 1) -> np.ndarray:
    """(B, N, N, guesses) float32 [b, i, j, g]: the rollout's effect of removing j on i, for histories
    (B, N, T, 2) (NaN where unobserved); guess 0 heads for a goal along the observed displacement,
    guess 1 (with ``guesses`` 2) along the last velocity. 0 on the diagonal and wherever i or j has no
    last observation."""
    h = np.asarray(history, np.float64)
    B, N = h.shape[:2]
    valid = np.all(np.isfinite(h), axis=-1)                          # (B, N, T)
    present = valid[:, :, -1]
    if not present.any():
        return np.zeros((B, N, N, guesses), np.float32)
    pos = np.nan_to_num(h[:, :, -1])
    both = valid[:, :, -1] & valid[:, :, -2]
    vel = np.where(both[..., None], np.nan_to_num(h[:, :, -1] - h[:, :, -2]) / FRAME_DT, 0.0)
    first = np.argmax(valid, axis=-1)                                 # the earliest observed step
    heading = pos - np.take_along_axis(np.nan_to_num(h), first[..., None, None], 2)[:, :, 0]
    goals = [_ahead(pos, heading), _ahead(pos, vel)][:guesses]
    # Every guess in one batch of scenes: one rollout call.
    crowd = Crowd.from_arrays(np.tile(pos, (guesses, 1, 1)), np.tile(vel, (guesses, 1, 1)),
                              np.concatenate(goals), np.tile(present, (guesses, 1)))
    effects = present_removal(crowd, PRED_FRAMES, PARAMS)[3]            # (guesses * B, N, N)
    return np.nan_to_num(effects).reshape(guesses, B, N, N).transpose(1, 2, 3, 0).astype(np.float32)
