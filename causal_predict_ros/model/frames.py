"""Per-agent frames: each agent's history seen from its last observed position, heading along +y.

This is the paper's ego normalisation applied to every agent at once. It uses only the agent's own
observed history, never a statistic over the scene, so removing another agent cannot change it.
"""
from __future__ import annotations

import torch

MIN_STEP = 1e-3  # m: a last displacement shorter than this gives no heading (the frame stays world-aligned)


def last_valid(valid: torch.Tensor) -> torch.Tensor:
    """Index of the last True along the last axis (0 where none)."""
    T = valid.shape[-1]
    idx = torch.arange(T, device=valid.device).expand_as(valid)
    return torch.where(valid, idx, torch.zeros_like(idx)).amax(-1)


def last_two(valid: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Indices of the last valid step and of the valid step before it (-1 where none), along the last axis."""
    T = valid.shape[-1]
    last = last_valid(valid)
    idx = torch.arange(T, device=valid.device).expand_as(valid)
    prev = torch.where(valid & (idx < last[..., None]), idx, torch.full_like(idx, -1)).amax(-1)
    return last, prev


def _at(hist: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    return torch.gather(hist, -2, index.clamp(min=0)[..., None, None].expand(*index.shape, 1, 2)).squeeze(-2)


def agent_frames(hist: torch.Tensor, valid: torch.Tensor):
    """Origins (..., 2) and rotations (..., 2, 2) mapping world offsets into each agent's frame.

    hist (..., T, 2) world positions (anything where invalid), valid (..., T) bool.
    """
    last, prev = last_two(valid)           # the previous valid step gives the heading
    origin = _at(hist, last)
    step = origin - _at(hist, prev)
    length = step.norm(dim=-1)
    has_heading = (prev >= 0) & (length > MIN_STEP)
    unit = torch.where(has_heading[..., None], step / length.clamp(min=MIN_STEP)[..., None],
                       torch.tensor([0.0, 1.0], dtype=hist.dtype, device=hist.device))
    # Rotate so that `unit` maps to +y: rows are (right, forward) = ((uy, -ux), (ux, uy)).
    ux, uy = unit[..., 0], unit[..., 1]
    rot = torch.stack([torch.stack([uy, -ux], -1), torch.stack([ux, uy], -1)], -2)
    return origin, rot


def constant_velocity(hist: torch.Tensor, valid: torch.Tensor, rot: torch.Tensor, steps: int) -> torch.Tensor:
    """(..., steps, 2): each agent's offsets from its last observed position over the next ``steps`` frames
    at its last observed velocity, in its own frame (``rot``); 0 for an agent observed once. Across a
    missed step the velocity is the displacement over the gap divided by its length (the world-frame
    baseline, evaluation.metrics.constant_velocity, takes the last two frames as given)."""
    last, prev = last_two(valid)
    gap = (last - prev).clamp(min=1).to(hist.dtype)
    vel = torch.where((prev >= 0)[..., None], (_at(hist, last) - _at(hist, prev)) / gap[..., None], 0.0)
    ahead = torch.arange(1, steps + 1, dtype=hist.dtype, device=hist.device)[:, None] * vel[..., None, :]
    return torch.einsum("...ab,...kb->...ka", rot, ahead)


def to_local(points: torch.Tensor, origin: torch.Tensor, rot: torch.Tensor) -> torch.Tensor:
    """World points (..., K, 2) into the frames (origin (..., 2), rot (..., 2, 2))."""
    return torch.einsum("...ab,...kb->...ka", rot, points - origin[..., None, :])


def to_world(points: torch.Tensor, origin: torch.Tensor, rot: torch.Tensor) -> torch.Tensor:
    return torch.einsum("...ba,...kb->...ka", rot, points) + origin[..., None, :]
