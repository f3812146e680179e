"""Which way each observed agent is heading: the goal direction the rollout prior (sim/prior.py) gives it.

Goals are not observed, and they are what the prior lacks most: on a present test set the prior with
every agent's true goal direction separates causal from non-causal neighbours with AUC 0.955 where the
observed displacement gives 0.924 (docs/notebook/2026-12-21-goal-headings.md). Three rules:

- ``displacement``: from the agent's first observed position to its last.
- ``full_speed``: toward a point GOAL_AHEAD metres on from the end of the agent's last frame walked
  straight at full speed (ORCA walks the preferred velocity, which points at the goal, when nothing
  constrains it), the displacement where no frame was.
- ``learned``: a small network's estimate (model/heading_net.py, trained on the simulator's goals by
  train/heading.py) from the agent's own track and its nearest neighbours' last positions, all in the
  agent's frame. Its weights come as arrays, and it runs here in numpy: the prior process of the
  predictor node loads no model.
"""
from __future__ import annotations

import numpy as np

from ..constants import FRAME_DT, HEADING_RULES
from .params import SimParams

GOAL_AHEAD = 10.0        # m: the rollout's goals lie this far along an agent's heading
FULL_SPEED = 0.995       # a frame's displacement over its full-speed length: walked straight at full speed
NEIGHBOURS = 6           # nearest neighbours the learned rule reads
NEIGHBOUR_FRAMES = 3     # their last observed frames it reads
SCALE = 3.0              # m: positions are divided by this


def ahead(pos: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Points GOAL_AHEAD metres on from ``pos`` along ``direction`` (..., 2); ``pos`` where it is ~0."""
    length = np.linalg.norm(direction, axis=-1, keepdims=True)
    return pos + np.where(length > 1e-3, direction / np.maximum(length, 1e-9) * GOAL_AHEAD, 0.0)


def displacement(hn: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(B, N, 2): from each agent's first observed position to its last (hn: histories with NaN as 0)."""
    first = np.argmax(valid, axis=-1)
    return hn[:, :, -1] - np.take_along_axis(hn, first[..., None, None], 2)[:, :, 0]


def full_speed(hn: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(B, N, 2): the ``full_speed`` rule's heading (the module's docstring)."""
    step = np.diff(hn, axis=2)                                        # (B, N, T-1, 2)
    straight = valid[:, :, 1:] & valid[:, :, :-1] & (
        np.linalg.norm(step, axis=-1) >= FULL_SPEED * SimParams.max_speed * FRAME_DT)
    last = np.where(straight, np.arange(step.shape[2]), -1).max(-1)   # (B, N), -1 for none
    at = np.maximum(last, 0)[..., None, None]
    aim = ahead(np.take_along_axis(hn, at + 1, 2)[:, :, 0], np.take_along_axis(step, at, 2)[:, :, 0])
    return np.where((last >= 0)[..., None], aim - hn[:, :, -1], displacement(hn, valid))


def agent_frames(hn: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each agent's frame, (B, N, 2, 2) with rows its x and y axes (x along the displacement, else the
    last step, else the world's x), and whether the learned rule applies (B, N): the agent is observed
    now and has moved."""
    disp = displacement(hn, valid)
    moved = np.linalg.norm(disp, axis=-1) > 1e-3
    last = np.where((valid[:, :, -1] & valid[:, :, -2])[..., None], hn[:, :, -1] - hn[:, :, -2], 0.0)
    x = np.where(moved[..., None], disp, last)
    n = np.linalg.norm(x, axis=-1, keepdims=True)
    x = np.where(n > 1e-9, x / np.maximum(n, 1e-9), np.array([1.0, 0.0]))
    frames = np.stack([x, np.stack([-x[..., 1], x[..., 0]], -1)], -2)
    return frames, valid[:, :, -1] & moved


def features(h: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The learned rule's inputs for histories (B, N, T, 2), NaN where unobserved: (B, N, F) float32 (the
    agent's track relative to its present position and which frames are observed, the ``full_speed``
    heading, and the NEIGHBOURS nearest present agents' last NEIGHBOUR_FRAMES positions, each masked
    where unobserved, all in the agent's frame), the frames (B, N, 2, 2), and where the rule applies."""
    h = np.asarray(h, np.float64)
    B, N, T, _ = h.shape
    valid = np.all(np.isfinite(h), axis=-1)
    hn = np.where(valid[..., None], h, 0.0)
    frames, usable = agent_frames(hn, valid)
    pos = hn[:, :, -1]

    def local(v: np.ndarray) -> np.ndarray:                          # (B, N, ..., 2) into each agent's frame
        return np.einsum("bn...k,bnak->bn...a", v, frames)
    own = local(hn - pos[:, :, None]) * valid[..., None]
    fast = local(full_speed(hn, valid))
    fast = fast / np.maximum(np.linalg.norm(fast, axis=-1, keepdims=True), 1e-9)
    present = valid[:, :, -1]
    dist = np.linalg.norm(pos[:, None] - pos[:, :, None], axis=-1)   # [b, i, j]
    dist = np.where(present[:, None] & present[:, :, None] & ~np.eye(N, dtype=bool), dist, np.inf)
    k = min(NEIGHBOURS, N - 1)
    near = np.argsort(dist, -1, kind="stable")[..., :k]             # (B, i, k)
    found = np.isfinite(np.take_along_axis(dist, near, -1))
    recent = hn[:, :, T - NEIGHBOUR_FRAMES:]                           # (B, j, F, 2)
    seen = valid[:, :, T - NEIGHBOUR_FRAMES:]
    pick = np.arange(B)[:, None, None]
    rel = local((recent[pick, near] - pos[:, :, None, None]).reshape(B, N, k * NEIGHBOUR_FRAMES, 2))
    rel = rel.reshape(B, N, k, NEIGHBOUR_FRAMES, 2) * (seen[pick, near] & found[..., None])[..., None]
    pad = NEIGHBOURS - k                                              # fewer slots than neighbours read
    rel = np.concatenate([rel, np.zeros((B, N, pad, NEIGHBOUR_FRAMES, 2))], 2)
    found = np.concatenate([found, np.zeros((B, N, pad), bool)], 2)
    out = np.concatenate([own.reshape(B, N, -1) / SCALE, valid, fast, rel.reshape(B, N, -1) / SCALE, found], -1)
    return out.astype(np.float32), frames, usable


def feature_count(steps: int) -> int:
    return steps * 3 + 2 + NEIGHBOURS * (NEIGHBOUR_FRAMES * 2 + 1)


def mlp(x: np.ndarray, weights: list[np.ndarray]) -> np.ndarray:
    """The learned rule's network on features (..., F): linear layers (weights [W0, b0, W1, b1, ...],
    W as torch's (out, in)) with ReLU between, its output added to the agent's x axis and made a unit
    vector (..., 2) in the agent's frame (model/heading_net.HeadingNet is the same network in torch)."""
    for k in range(0, len(weights), 2):
        # einsum, not a BLAS matmul: BLAS's worker threads spin on after a call and slow the rollout's numba
        # threads that follow (the prior 1.3x at 40 agents: docs/notebook/2026-12-21-goal-headings.md#costs).
        x = np.einsum("...i,oi->...o", x, weights[k]) + weights[k + 1]
        if k + 2 < len(weights):
            x = np.maximum(x, 0.0)
    x = x + np.array([1.0, 0.0], x.dtype)
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-6)


def goal_heading(h: np.ndarray, rule: str = "displacement", weights: list[np.ndarray] | None = None) -> np.ndarray:
    """(B, N, 2): the direction each agent is taken to head for, from histories h (B, N, T, 2), NaN
    where unobserved, by ``rule`` (the module's docstring); ``weights``: the learned rule's network."""
    if rule not in HEADING_RULES:
        raise ValueError(f"heading rule must be one of {', '.join(HEADING_RULES)}, not {rule!r}")
    h = np.asarray(h, np.float64)
    valid = np.all(np.isfinite(h), axis=-1)
    hn = np.where(valid[..., None], h, 0.0)
    if rule == "displacement":
        return displacement(hn, valid)
    if rule == "full_speed":
        return full_speed(hn, valid)
    if weights is None:
        raise ValueError("the learned heading rule needs its network's weights")
    frames_read = (weights[0].shape[1] - feature_count(0)) // 3
    if h.shape[2] > frames_read:
        raise ValueError(f"the learned heading rule's network reads {frames_read} frames, not {h.shape[2]}")
    # A shorter window (a prior from the tracks some frames back) reads as tracks begun that much later.
    full = np.concatenate([np.full(h.shape[:2] + (frames_read - h.shape[2], 2), np.nan), h], axis=2)
    x, frames, usable = features(full)
    direction = np.einsum("bna,bnak->bnk", mlp(x.astype(np.float64), weights), frames)
    return np.where(usable[..., None], direction, displacement(hn, valid))
