"""Prediction loss and the paper's causal regularisers (docs/reference.md, "The regularisers")."""
from __future__ import annotations

import torch

from ..constants import CAUSAL_MIN, NON_CAUSAL_MAX


def prediction_loss(out: dict, future: torch.Tensor, target_mask: torch.Tensor, ade_fde_weight: float = 100.0):
    """Laplace NLL + weight x (ADE + FDE), averaged over target agents.

    out: the model's output for one variant per scene (mu (B, 1, N, 12, 2) world, mu_local, scale,
    origin, rot); future (B, N, 12, 2) world; target_mask (B, N) which agents have a full future.
    """
    from ..model import frames
    target_local = frames.to_local(torch.nan_to_num(future), out["origin"], out["rot"])
    mu, scale = out["mu_local"][:, 0], out["scale"][:, 0]
    nll = ((target_local - mu).abs() / scale + torch.log(2 * scale)).sum(-1).mean(-1)     # (B, N)
    dist = (out["mu"][:, 0] - torch.nan_to_num(future)).norm(dim=-1)                       # (B, N, 12)
    per_agent = nll + ade_fde_weight * (dist.mean(-1) + dist[..., -1])
    w = target_mask.float()
    count = w.sum().clamp(min=1.0)
    with torch.no_grad():
        stats = {"ade": float((dist.mean(-1) * w).sum() / count), "fde": float((dist[..., -1] * w).sum() / count)}
    return (per_agent * w).sum() / count, stats


def effect_loss(factual_mu, cf_mu, future, cf_future, mask):
    """ACE as a loss: per agent, how far the forecast moves when the agent is removed (mean over the 12
    steps) against how far the simulated future moves.

    factual_mu, cf_mu (M, N, 12, 2) world forecasts with and without the removed agent; future,
    cf_future the simulated futures of the same scenes; mask (M, N) agents with both futures. Only
    magnitudes: matching the displacement vectors instead was tried and taught the model to predict no
    change (the directions are too uncertain; docs/results.md).
    """
    moved = (cf_mu - factual_mu).norm(dim=-1).mean(-1)
    true = torch.nan_to_num(cf_future - future).norm(dim=-1).mean(-1)
    w = mask.float()
    return ((moved - true).abs() * w).sum() / w.sum().clamp(min=1.0)


def effect_head_loss(estimated, true, weight, log_weight: float = 0.0):
    """The effect head against the labels: L1 (ACE itself) over the labelled pairs, each weighted by
    ``weight`` (0 where unlabelled), plus, with ``log_weight``, L1 between log(effect + 2 cm): the small
    effects' order, which L1 alone leaves flat."""
    true = torch.nan_to_num(true)
    err = (estimated - true).abs()
    if log_weight:
        err = err + log_weight * (torch.log(estimated + NON_CAUSAL_MAX) - torch.log(true + NON_CAUSAL_MAX)).abs()
    return (err * weight).sum() / weight.sum().clamp(min=1.0)


def cosine_distance(anchor: torch.Tensor, other: torch.Tensor) -> torch.Tensor:
    """1 - cosine similarity of L2-normalised embeddings."""
    return 1.0 - (anchor * other).sum(-1)


def contrastive_loss(anchor, cf, effects, valid, temperature: float = 0.2, generator=None):
    """InfoNCE per scene: the factual embedding close to one non-causal counterfactual (E <= 0.02),
    far from every causal one (E >= 0.1). Scenes lacking either contribute exactly zero.

    anchor (B, p); cf (B, K, p); effects, valid (B, K).
    """
    sim = (anchor[:, None] * cf).sum(-1) / temperature                  # (B, K)
    positive = valid & (effects <= NON_CAUSAL_MAX)
    negative = valid & (effects >= CAUSAL_MIN)
    usable = positive.any(1) & negative.any(1)
    if not usable.any():
        return anchor.sum() * 0.0
    # One positive per scene, drawn uniformly among the non-causal counterfactuals.
    noise = torch.rand(positive.shape, generator=generator, device=anchor.device)
    pick = torch.where(positive, noise, torch.full_like(noise, -1.0)).argmax(1)
    pos_sim = sim.gather(1, pick[:, None]).squeeze(1)
    neg = torch.where(negative, sim, torch.full_like(sim, float("-inf")))
    logits = torch.cat([pos_sim[:, None], neg], 1)
    per_scene = torch.logsumexp(logits, 1) - pos_sim
    return torch.where(usable, per_scene, torch.zeros_like(per_scene)).mean()


def ranking_loss(anchor, cf, effects, valid, margin: float = 0.001, min_gap: float = 0.2, max_gap: float = 0.5,
                 relative: bool = False):
    """Margin ranking per scene over pairs with E_i < E_j (gap within [min_gap, max_gap]):
    max(0, d_i - d_j + margin), so a larger effect must give a larger embedding distance.
    Scenes without such a pair contribute exactly zero. anchor (B, p); cf (B, K, p); effects, valid (B, K)."""
    return ranking_hinge(cosine_distance(anchor[:, None], cf), effects, valid, margin, min_gap, max_gap, relative)


def ranking_pairs(effects, valid, min_gap: float = 0.2, max_gap: float = 0.5):
    """(B, K, K) bool: [b, i, j] where counterfactuals i and j are both valid and E_j - E_i lies in
    [min_gap, max_gap] (the pairs the ranking loss compares). effects, valid (B, K)."""
    gap = effects[:, None, :] - effects[:, :, None]                         # [b, i, j] = E_j - E_i
    return valid[:, :, None] & valid[:, None, :] & (gap >= min_gap) & (gap <= max_gap)


def ranking_hinge(d, effects, valid, margin: float = 0.001, min_gap: float = 0.2, max_gap: float = 0.5,
                  relative: bool = False):
    """``ranking_loss`` of the distances d (B, K) themselves. With ``relative`` each scene's distances
    are first divided by their mean over its counterfactuals, so that shrinking every distance of a
    scene alike leaves the loss unchanged: only the order of the distances counts (ours, not the
    paper's: its absolute hinge is met by shrinking every distance, docs/results.md)."""
    if relative:
        count = valid.sum(1, keepdim=True).clamp(min=1)
        d = torch.where(valid, d, torch.zeros_like(d))
        d = d / (d.sum(1, keepdim=True) / count).clamp(min=1e-12)
    pair = ranking_pairs(effects, valid, min_gap, max_gap)
    hinge = torch.relu(d[:, :, None] - d[:, None, :] + margin)             # d_i - d_j + m
    count = pair.sum((1, 2))
    per_scene = (hinge * pair).sum((1, 2)) / count.clamp(min=1)
    return torch.where(count > 0, per_scene, torch.zeros_like(per_scene)).mean()
