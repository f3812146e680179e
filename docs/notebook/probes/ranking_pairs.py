"""How many ranking pairs the regulariser sees: per scene, the pairs of sampled counterfactuals whose
true effects on the ego lie pair_min_gap to pair_max_gap apart, for several counterfactuals per scene
(0: all of them, the authors' protocol), with the training sampler itself.

    .venv/bin/python docs/notebook/probes/ranking_pairs.py data/open_area_train --scenes 4000 \
        --out docs/results/ranking_pairs.json
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from causal_predict_ros.constants import EGO
from causal_predict_ros.files import write_json
from causal_predict_ros.sim.scene_set import load_scenes
from causal_predict_ros.train.config import TrainConfig
from causal_predict_ros.train.data import counterfactual_batch
from causal_predict_ros.train.losses import ranking_pairs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--scenes", type=int, default=4000, help="the first this many scenes")
    ap.add_argument("--per-scene", type=int, nargs="+", default=[4, 8, 0])
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    scenes, cfg = load_scenes(args.data), TrainConfig()
    idx = np.arange(min(args.scenes, len(scenes.present)))
    rows = []
    for per_scene in args.per_scene:
        picked, agents = counterfactual_batch(scenes, idx, per_scene, np.random.default_rng(0))
        effects = scenes.effects[idx[picked], EGO, agents]
        pairs = np.zeros(len(idx), dtype=np.int64)
        for r in range(len(idx)):
            e = torch.from_numpy(effects[picked == r][None])
            pairs[r] = int(ranking_pairs(e, torch.ones_like(e, dtype=torch.bool), cfg.pair_min_gap,
                                         cfg.pair_max_gap).sum())
        rows.append({"cf_per_scene": per_scene, "counterfactuals_per_scene": round(len(picked) / len(idx), 2),
                     "scenes_with_a_pair": round(float((pairs > 0).mean()), 3),
                     "pairs_per_scene": round(float(pairs.mean()), 2)})
        print(rows[-1])
    write_json(args.out, {"data": str(args.data), "scenes": len(idx),
                          "pair_gap_m": [cfg.pair_min_gap, cfg.pair_max_gap],
                          "results": rows})


if __name__ == "__main__":
    main()
