"""ADE, FDE and the average causal error (ACE) of the paper, per category and by effect quantile, and
how well the estimates order the true effects (AUC of causal against non-causal, Spearman).

Forecasts come from :meth:`Predictor.forecast`, the one prediction path of the project. The estimated
effect of neighbour j on the ego is the predictor's (``Predictor.estimator``): its model's effect
head, or the mean distance between the ego's forecast given the factual scene and given the
counterfactual scene without j (both in the world frame).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from ..constants import (
    CAUSAL_MIN,
    DIRECT_CAUSAL,
    EGO,
    INDIRECT_CAUSAL,
    NON_CAUSAL,
    NON_CAUSAL_MAX,
    OBS_FRAMES,
    PRED_FRAMES,
)
from ..sim.scene_set import SceneSet

QUANTILES = 4


def average_ranks(x: np.ndarray) -> np.ndarray:
    """Ranks 1..n of ``x``, tied values sharing the mean of their ranks."""
    ranks = np.empty(len(x))
    ranks[np.argsort(x, kind="stable")] = np.arange(1, len(x) + 1)
    _, inverse, counts = np.unique(x, return_inverse=True, return_counts=True)
    return (np.bincount(inverse, weights=ranks) / counts)[inverse]


def separation(true: np.ndarray, estimated: np.ndarray) -> tuple[float | None, float | None]:
    """How well estimated effects order the true ones: the AUC of telling causal neighbours (true effect
    >= CAUSAL_MIN) from non-causal ones (<= NON_CAUSAL_MAX), ties counting half, and Spearman's rank
    correlation over all pairs. None where there is nothing to compare."""
    causal, non_causal = true >= CAUSAL_MIN, true <= NON_CAUSAL_MAX
    auc = None
    if causal.any() and non_causal.any():
        n_c, n_n = int(causal.sum()), int(non_causal.sum())
        ranks = average_ranks(np.r_[estimated[causal], estimated[non_causal]])
        auc = float((ranks[:n_c].sum() - n_c * (n_c + 1) / 2) / (n_c * n_n))
    spearman = None
    if len(true) > 2 and np.ptp(true) > 0 and np.ptp(estimated) > 0:
        spearman = float(np.corrcoef(average_ranks(true), average_ranks(estimated))[0, 1])
    return auc, spearman


def against_zero(true: np.ndarray, estimated: np.ndarray, category: np.ndarray) -> dict:
    """ACE by category over labelled pairs (1-D arrays), AUC and Spearman, and ACE-DC and ACE-IC over
    the zero estimator's ("nobody affects anybody": its error on a pair is the true effect) on the same
    pairs: issue 14's scorecard (evaluate, tools/effect_targets.py). None where a category has no pair."""
    err = np.abs(estimated - true)
    out: dict[str, Any] = {}
    for key, code in (("ace_nc", NON_CAUSAL), ("ace_dc", DIRECT_CAUSAL), ("ace_ic", INDIRECT_CAUSAL)):
        m = category == code
        out[key] = float(err[m].mean()) if m.any() else None
        if code != NON_CAUSAL:
            out[f"{key[4:]}_vs_zero"] = float(err[m].mean() / true[m].mean()) if m.any() else None
    out["auc"], out["spearman"] = separation(true, estimated)
    return out


def displacement(forecast: np.ndarray, future: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-agent ADE and FDE, (..., 12, 2) against (..., 12, 2)."""
    d = np.linalg.norm(forecast - future, axis=-1)
    return d.mean(-1), d[..., -1]


def constant_velocity(last: np.ndarray, previous: np.ndarray, horizon: int = PRED_FRAMES) -> np.ndarray:
    """(..., horizon, 2): the displacement from ``previous`` to ``last`` (..., 2), repeated from ``last``."""
    return last[..., None, :] + (last - previous)[..., None, :] * np.arange(1, horizon + 1)[:, None]


def scene_forecasts(predictor, scenes: SceneSet, idx: np.ndarray, with_effects: bool, chunk: int = 64):
    """Ego forecasts for the factual scenes and, optionally, the ego's estimated effect of each neighbour.

    Returns the ego's factual forecasts (len(idx), 12, 2) and estimated effects (len(idx), N) (NaN
    where no neighbour). Only the ego is decoded; every agent still shapes its forecast. The estimate
    is the predictor's (``Predictor.estimator``): the effect head's, or the ego forecast again in each
    counterfactual scene (for ``present`` labels, the factual scene without the agent's history)."""
    factual = np.concatenate([predictor.forecast(scenes.past[idx[i:i + chunk]], agent=EGO)
                              for i in range(0, len(idx), chunk)])
    if not with_effects:
        return factual, None
    N = scenes.present.shape[1]
    est = np.full((len(idx), N), np.nan)
    rows, agents = np.nonzero(scenes.present[idx])
    keep = agents != EGO
    rows, agents = rows[keep], agents[keep]
    if predictor.estimator == "head":
        head = np.concatenate([predictor.effect_rows(scenes.past[idx[i:i + chunk]], EGO)
                               for i in range(0, len(idx), chunk)])
        est[rows, agents] = head[rows, agents]
        return factual, est
    est[rows, agents] = removal_estimates(predictor, scenes, idx[rows], agents, factual[rows], chunk=chunk * 4)
    return factual, est


def removal_estimates(predictor, scenes: SceneSet, scene: np.ndarray, agent: np.ndarray, factual: np.ndarray,
                      keep_ego_past: bool = False, chunk: int = 256) -> np.ndarray:
    """The removal estimate of each (scene, agent) pair's effect on the ego: the distance (mean over the
    12 steps) between the ego's factual forecast (factual (M, 12, 2)) and its forecast in the scene
    without the agent. ``keep_ego_past``: the counterfactual scene with the ego's factual past, so
    that only the others' pasts differ (for ``start`` labels, where the removal changes the ego's own
    past too: what the model infers from the others alone)."""
    assert scenes.cf is not None        # estimates need the counterfactual scenes
    out = np.empty(len(scene))
    for i in range(0, len(scene), chunk):
        s, a = scene[i:i + chunk], agent[i:i + chunk]
        cf_past = scenes.cf[s, a, :, :OBS_FRAMES].astype(np.float32)
        if keep_ego_past:
            cf_past[:, EGO] = scenes.past[s, EGO]
        cf_fc = predictor.forecast(cf_past, agent=EGO)
        out[i:i + chunk] = np.linalg.norm(cf_fc - factual[i:i + chunk], axis=-1).mean(-1)
    return out


def _slopes(true, est, cat, pair) -> dict:
    """Slope of estimated on true effect for direct and indirect causal neighbours (None for < 3)."""
    out = {}
    for key, code in (("slope_direct", DIRECT_CAUSAL), ("slope_indirect", INDIRECT_CAUSAL)):
        m = pair & (cat == code)
        out[key] = float(np.polyfit(true[m], est[m], 1)[0]) if m.sum() > 2 else None
    return out


def evaluate(predictor, scenes: SceneSet, max_scenes: int | None = None, seed: int = 0,
             others_only: bool = True) -> dict:
    """Metrics of the ego (slot 0) over a scene set; ACE keys are None without causal labels.
    ``others_only``: for ``start`` labels and the removal estimator, also the estimate with the ego's
    own past kept (key ``others_only``)."""
    n = len(scenes)
    idx = np.arange(n)
    if max_scenes is not None and max_scenes < n:
        idx = np.sort(np.random.default_rng(seed).choice(n, max_scenes, replace=False))
    labelled = scenes.cf is not None and scenes.effects is not None
    factual, est = scene_forecasts(predictor, scenes, idx, labelled)
    future = scenes.future[idx]
    scored = np.isfinite(future[:, EGO]).all((-1, -2)) & np.isfinite(factual).all((-1, -2))
    ade, fde = displacement(factual[scored], future[scored, EGO])
    result: dict[str, Any] = {"scenes": int(len(idx)), "scored": int(scored.sum()), "ade": float(ade.mean()),
              "fde": float(fde.mean()), "ace": None, "ace_nc": None, "ace_dc": None, "ace_ic": None,
              "dc_vs_zero": None, "ic_vs_zero": None, "auc": None, "spearman": None, "ace_by_quantile": None}
    if not labelled:
        return result
    assert scenes.effects is not None and scenes.category is not None
    true = scenes.effects[idx, EGO].astype(np.float64)
    cat = scenes.category[idx, EGO]
    pair = np.isfinite(true) & np.isfinite(est)
    err = np.abs(est - true)
    result["ace"] = float(err[pair].mean())
    result.update(against_zero(true[pair], est[pair], cat[pair]))
    edges = np.quantile(true[pair], np.linspace(0, 1, QUANTILES + 1))
    bins = np.clip(np.searchsorted(edges, true[pair], side="right") - 1, 0, QUANTILES - 1)
    result["ace_by_quantile"] = [{"effect_from": float(edges[q]), "effect_to": float(edges[q + 1]),
                                  "ace": float(err[pair][bins == q].mean()) if (bins == q).any() else None}
                                 for q in range(QUANTILES)]
    # Regression of estimated on true effect, for causal agents (the paper's under-estimation finding).
    result.update(_slopes(true, est, cat, pair))
    if others_only and scenes.removal == "start" and predictor.estimator == "removal":
        # The same with the ego's factual past in every counterfactual scene: how much of the estimate
        # comes from the others' changed pasts rather than the ego's own.
        r, a = np.nonzero(pair)
        others = np.full_like(est, np.nan)
        others[r, a] = removal_estimates(predictor, scenes, idx[r], a, factual[r], keep_ego_past=True)
        err_o = np.abs(others - true)
        result["others_only"] = {**{key: float(err_o[pair & (cat == code)].mean()) if (pair & (cat == code)).any()
                                    else None for key, code in (("ace_dc", DIRECT_CAUSAL),
                                                                ("ace_ic", INDIRECT_CAUSAL))},
                                 **_slopes(true, others, cat, pair)}
    result["_pairs"] = {"true": true[pair], "estimated": est[pair], "category": cat[pair]}
    return result


def all_agent_scores(predictor, scenes: SceneSet, chunk: int = 32) -> dict:
    """ADE and FDE over every agent observed at all 8 past and 12 future points of every scene, each
    forecast from the one pass over its scene (a windows dataset loaded one scene per window scores each
    complete agent once: the benchmark protocol, without a pass per agent)."""
    errors = []
    order = np.argsort(scenes.sizes(), kind="stable")          # similar sizes batched: little padding
    for i in range(0, len(order), chunk):
        idx = order[i:i + chunk]
        past, future = scenes.past[idx], scenes.future[idx]
        complete = np.isfinite(past).all((-1, -2)) & np.isfinite(future).all((-1, -2))
        forecast = predictor.forecast(past)
        errors.append(displacement(forecast[complete], future[complete]))
    ade, fde = (np.concatenate(e) for e in zip(*errors)) if errors else (np.zeros(0), np.zeros(0))
    return {"agents": int(len(ade)), "ade": float(ade.mean()) if len(ade) else None,
            "fde": float(fde.mean()) if len(fde) else None}
