"""A learned estimator of every neighbour's present-removal effect: one pass for the whole matrix.

The paper's estimator forecasts agent i again with j's history deleted and measures how far the
forecast moves. That answers a question the forecaster was never trained on (a scene in which j
vanishes now), and a forecaster right on average barely moves: on fresh present-removal test sets it
separates causal from non-causal neighbours with AUC 0.72-0.74. This head instead reads, for each
pair (i, j), the encoder's final states of i and j, the pair's geometry over the observed steps, paths
through third agents and, optionally, the crowd model's own rollout guess (sim/prior.py), and is
trained against the simulator's present-removal labels (train config ``effect_head_weight``): AUC
0.94 on the same sets (docs/results.md, "Causal effects online: the effect head").

It reads the pairs' geometry directly, not through social attention's radius, so a neighbour beyond
the first layer's radius can still get an effect.
"""
from __future__ import annotations

from typing import cast

import torch
from torch import nn

from ..constants import FRAME_DT, PRED_FRAMES

# Geometry in units that keep the inputs near 1: metres / 5, metres per second / 2.
_SCALE = torch.tensor([0.2, 0.2, 0.2, 0.5, 0.5, 1.0, 1.0])
_HORIZON = PRED_FRAMES * FRAME_DT


def closest_approach(offset: torch.Tensor, dvel: torch.Tensor) -> torch.Tensor:
    """(..., 2): time (s, within the forecast horizon) and distance (m) of closest approach of j to i at
    constant velocity, from j's offset and relative velocity (..., 2)."""
    t = -(offset * dvel).sum(-1) / (dvel * dvel).sum(-1).clamp(min=1e-6)
    t = t.clamp(0.0, _HORIZON)
    d = (offset + dvel * t[..., None]).norm(dim=-1)
    return torch.stack([t / _HORIZON, d * 0.2], -1)


CONTEXT = 32     # channels of the indirect-path update


def first_layer_inputs(d_model: int, steps: int, prior: int) -> int:
    """Inputs of the head's first layer: [state_i, state_j, the pair's steps, j's view of i, closest
    approach, log(prior + 0.02) and prior for each guess] (EffectHead.forward's order)."""
    return 2 * d_model + steps * 8 + 7 + 2 + 2 * prior


def grow_prior(state: dict, d_model: int, steps: int, guesses: int, more: int, prefix: str = "") -> dict:
    """A state_dict whose head (keys ``prefix`` + EffectHead's) read ``guesses`` rollout guesses, made to
    read ``more``: the new guesses' input weights are zero, so the grown head starts as the one it grew
    from."""
    if not 1 <= guesses <= more:
        raise ValueError(f"a head reading {guesses} prior guesses cannot grow to read {more}")
    w = state[prefix + "net.0.weight"]
    base = first_layer_inputs(d_model, steps, 0)
    if w.shape[1] != first_layer_inputs(d_model, steps, guesses):
        raise ValueError(f"the head's first layer has {w.shape[1]} inputs, not "
                         f"{first_layer_inputs(d_model, steps, guesses)}")
    pad = w.new_zeros(w.shape[0], more - guesses)
    logs, values = w[:, base:base + guesses], w[:, base + guesses:]
    return {**state, prefix + "net.0.weight": torch.cat([w[:, :base], logs, pad, values, pad], 1)}


class EffectHead(nn.Module):
    """Pair features -> a hidden state per pair, one update over indirect paths, -> the effect.

    The update lets pair (i, j) hear of every path j -> k -> i: the sum over third agents k of a
    product of what pair (k, j) and pair (i, k) carry (a triangle update). Effects that pass through
    someone else, indirect causal ones, are invisible to the pair's own features."""

    def __init__(self, d_model: int, steps: int, width: int, prior: int = 0):
        super().__init__()
        self.norm = nn.LayerNorm(d_model)
        self.prior = prior
        self.net = nn.Sequential(nn.Linear(first_layer_inputs(d_model, steps, prior), width), nn.GELU(),
                                 nn.Linear(width, width), nn.GELU(), nn.Linear(width, 1))
        self.to_path = nn.Linear(width, 2 * CONTEXT)
        self.path_norm = nn.LayerNorm(CONTEXT)
        self.from_path = nn.Linear(CONTEXT, width)

    def forward(self, state: torch.Tensor, pairs: torch.Tensor, valid: torch.Tensor,
                prior: torch.Tensor | None = None) -> torch.Tensor:
        """Effects (B, N, N) [i, j] >= 0 in metres.

        state (B, N, d): each agent's encoder state at its last step; pairs (B, N, T, N, 7) [i, t, j],
        j relative to i in i's frame (autobots.pair_features); valid (B, N, T); prior (B, N, N, guesses):
        the crowd model's rollout estimates (sim/prior.py), for a head built with ``prior`` guesses."""
        if self.prior and prior is None:
            raise ValueError("this effect head reads the rollout prior (sim/prior.py): pass prior")
        B, N, T, _, _ = pairs.shape
        both = (valid[:, :, :, None] & valid.transpose(1, 2)[:, None]).to(pairs.dtype)   # (B, N, T, N) [i, t, j]
        geo = pairs * _SCALE.to(pairs) * both[..., None]
        steps = torch.cat([geo, both[..., None]], -1).permute(0, 1, 3, 2, 4).reshape(B, N, N, T * 8)
        seen_by_j = geo[:, :, -1].transpose(1, 2)             # (B, N, N, 7): i relative to j, in j's frame
        approach = closest_approach(pairs[:, :, -1, :, 0:2], pairs[:, :, -1, :, 3:5]) * both[:, :, -1, :, None]
        s = self.norm(state)
        # The first layer on [state_i, state_j, pair features], with the agents' parts computed once per
        # agent instead of once per pair (the same sums).
        first = cast(nn.Linear, self.net[0])
        w, d = first.weight, s.shape[-1]
        per_pair = [steps, seen_by_j, approach]
        if self.prior:
            assert prior is not None
            per_pair += [torch.log(prior + 0.02), prior]
        x = nn.functional.linear(torch.cat(per_pair, -1), w[:, 2 * d:], first.bias)
        x = x + (s @ w[:, :d].T)[:, :, None] + (s @ w[:, d:2 * d].T)[:, None]
        h = self.net[1](x)
        seen = valid.any(-1)
        pair = seen[:, :, None] & seen[:, None] & ~torch.eye(N, dtype=torch.bool, device=h.device)
        into, out_of = (self.to_path(h) * pair[..., None].to(h)).chunk(2, -1)       # [i, k], [k, j]
        paths = torch.einsum("bikc,bkjc->bijc", into, out_of) / seen.sum(-1).clamp(min=1)[:, None, None, None]
        h = h + self.from_path(self.path_norm(paths))
        return nn.functional.softplus(self.net[2:](h)[..., 0])
