"""What the ranking regulariser asks of a model's embeddings, and how much of it the model already does.

For each model, over the ego's counterfactual scenes (all of them per scene, eval mode: no dropout,
no hidden track starts), the embedding distance d = 1 - cos(factual, counterfactual) of each removal,
and for every ranking pair (true effects E_i < E_j, pair_min_gap to pair_max_gap apart) whether the
pair is in the right order (d_j > d_i) and whether the hinge max(0, d_i - d_j + margin) is zero.

    .venv/bin/python docs/notebook/probes/ranking_hinge.py data/open_area_val --models runs/baseline/best.pt \\
        runs/paper_control_s0/best.pt runs/paper_ranking_s0/best.pt --out docs/results/ranking_hinge.json
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from causal_predict_ros.constants import CAUSAL_MIN, EGO, NON_CAUSAL_MAX, OBS_FRAMES
from causal_predict_ros.files import write_json
from causal_predict_ros.model import checkpoint
from causal_predict_ros.sim.scene_set import load_scenes
from causal_predict_ros.train.config import TrainConfig
from causal_predict_ros.train.data import counterfactual_batch, to_tensors
from causal_predict_ros.train.losses import ranking_pairs


@torch.no_grad()
def distances(model, scenes, idx, batch: int = 64):
    """Per counterfactual (scene row, removed agent, true effect, d)."""
    rows, agents = counterfactual_batch(scenes, idx, 0, np.random.default_rng(0))
    d = np.empty(len(rows))
    for start in range(0, len(idx), batch):
        part = np.arange(start, min(start + batch, len(idx)))
        past, valid = to_tensors(scenes.past[idx[part]].astype(np.float32))
        anchor = model.embedding(model.encode(past, valid, only=EGO)[0][:, 0, 0])
        sel = np.flatnonzero((rows >= part[0]) & (rows <= part[-1]))
        cf = scenes.cf[idx[rows[sel]], agents[sel], :, :OBS_FRAMES].astype(np.float32)
        cf_past, cf_valid = to_tensors(cf)
        cf_emb = model.embedding(model.encode(cf_past, cf_valid, only=EGO)[0][:, 0, 0])
        d[sel] = (1.0 - (anchor[rows[sel] - part[0]] * cf_emb).sum(-1)).numpy()
    return rows, agents, scenes.effects[idx[rows], EGO, agents], d


def summary(rows, effects, d, cfg: TrainConfig) -> dict:
    ordered, satisfied, hinge = [], [], []
    for r in np.unique(rows):
        e, dist = torch.from_numpy(effects[rows == r][None]), d[rows == r]
        pair = ranking_pairs(e, torch.ones_like(e, dtype=torch.bool), cfg.pair_min_gap, cfg.pair_max_gap)
        i, j = pair[0].nonzero(as_tuple=True)
        i, j = i.numpy(), j.numpy()
        ordered.extend(dist[j] > dist[i])
        h = np.maximum(0.0, dist[i] - dist[j] + cfg.margin)
        satisfied.extend(h == 0)
        hinge.extend(h)
    causal, non_causal = d[effects >= CAUSAL_MIN], d[effects <= NON_CAUSAL_MAX]
    return {"pairs": len(hinge), "right_order": round(float(np.mean(ordered)), 3),
            "hinge_zero": round(float(np.mean(satisfied)), 3), "mean_hinge": float(np.mean(hinge)),
            "median_d_causal": float(np.median(causal)), "median_d_non_causal": float(np.median(non_causal)),
            "spearman_d_vs_effect": round(_spearman(d, effects), 3)}


def _spearman(a, b) -> float:
    ra, rb = np.argsort(np.argsort(a)), np.argsort(np.argsort(b))
    return float(np.corrcoef(ra, rb)[0, 1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--models", type=Path, nargs="+", required=True)
    ap.add_argument("--scenes", type=int, default=500, help="the first this many scenes")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    torch.set_num_threads(1)
    scenes, cfg = load_scenes(args.data), TrainConfig()
    idx = np.arange(min(args.scenes, len(scenes.present)))
    results = []
    for path in args.models:
        model = checkpoint.load(path)[0].eval()
        rows, _, effects, d = distances(model, scenes, idx)
        results.append({"model": str(path), **summary(rows, effects, d, cfg)})
        print(results[-1], flush=True)
    write_json(args.out, {"data": str(args.data), "scenes": len(idx), "margin": cfg.margin,
                          "pair_gap_m": [cfg.pair_min_gap, cfg.pair_max_gap], "results": results})


if __name__ == "__main__":
    main()
