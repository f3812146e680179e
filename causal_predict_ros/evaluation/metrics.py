"""ADE, FDE and the average causal error (ACE) of the paper, per category and by effect quantile, and
how well the estimates order the true effects (AUC of causal against non-causal, Spearman).

Forecasts come from :meth:`Predictor.forecast`, the one prediction path of the project. The estimated
effect of neighbour j on the ego is the mean distance between the ego's forecast given the factual
scene and given the counterfactual scene without j (both in the world frame).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from ..constants import CAUSAL_MIN, DIRECT_CAUSAL, EGO, INDIRECT_CAUSAL, NON_CAUSAL, NON_CAUSAL_MAX, OBS_FRAMES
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


def displacement(forecast: np.ndarray, future: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-agent ADE and FDE, (..., 12, 2) against (..., 12, 2)."""
    d = np.linalg.norm(forecast - future, axis=-1)
    return d.mean(-1), d[..., -1]


def scene_forecasts(predictor, scenes: SceneSet, idx: np.ndarray, with_effects: bool, chunk: int = 64):
    """Ego forecasts for the factual scenes and, optionally, the ego's estimated effect of each neighbour.

    Returns the ego's factual forecasts (len(idx), 12, 2) and estimated effects (len(idx), N) (NaN
    where no neighbour). Only the ego is decoded; every agent still shapes its forecast."""
    factual = np.concatenate([predictor.forecast(scenes.past[idx[i:i + chunk]], agent=EGO)
                              for i in range(0, len(idx), chunk)])
    if not with_effects:
        return factual, None
    assert scenes.cf is not None        # with_effects asks for the counterfactual scenes
    N = scenes.present.shape[1]
    est = np.full((len(idx), N), np.nan)
    rows, agents = np.nonzero(scenes.present[idx])
    keep = agents != EGO
    rows, agents = rows[keep], agents[keep]
    for i in range(0, len(rows), chunk * 4):
        r, a = rows[i:i + chunk * 4], agents[i:i + chunk * 4]
        cf_past = scenes.cf[idx[r], a, :, :OBS_FRAMES].astype(np.float32)
        cf_fc = predictor.forecast(cf_past, agent=EGO)
        est[r, a] = np.linalg.norm(cf_fc - factual[r], axis=-1).mean(-1)
    return factual, est


def evaluate(predictor, scenes: SceneSet, max_scenes: int | None = None, seed: int = 0) -> dict:
    """Metrics of the ego (slot 0) over a scene set; ACE keys are None without causal labels."""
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
              "auc": None, "spearman": None, "ace_by_quantile": None}
    if not labelled:
        return result
    assert scenes.effects is not None and scenes.category is not None
    true = scenes.effects[idx, EGO].astype(np.float64)
    cat = scenes.category[idx, EGO]
    pair = np.isfinite(true) & np.isfinite(est)
    err = np.abs(est - true)
    result["ace"] = float(err[pair].mean())
    for key, code in (("ace_nc", NON_CAUSAL), ("ace_dc", DIRECT_CAUSAL), ("ace_ic", INDIRECT_CAUSAL)):
        m = pair & (cat == code)
        result[key] = float(err[m].mean()) if m.any() else None
    result["auc"], result["spearman"] = separation(true[pair], est[pair])
    edges = np.quantile(true[pair], np.linspace(0, 1, QUANTILES + 1))
    bins = np.clip(np.searchsorted(edges, true[pair], side="right") - 1, 0, QUANTILES - 1)
    result["ace_by_quantile"] = [{"effect_from": float(edges[q]), "effect_to": float(edges[q + 1]),
                                  "ace": float(err[pair][bins == q].mean()) if (bins == q).any() else None}
                                 for q in range(QUANTILES)]
    # Regression of estimated on true effect, for causal agents (the paper's under-estimation finding).
    for key, code in (("slope_direct", DIRECT_CAUSAL), ("slope_indirect", INDIRECT_CAUSAL)):
        m = pair & (cat == code)
        result[key] = float(np.polyfit(true[m], est[m], 1)[0]) if m.sum() > 2 else None
    result["_pairs"] = {"true": true[pair], "estimated": est[pair], "category": cat[pair]}
    return result
