"""Probe: how well the prior's fourth channel (j looks direct for i: sim/prior.py) separates the label
categories, and what scaling the estimates of the pairs it calls indirect would do, for one model.

    NUMBA_NUM_THREADS=2 .venv/bin/python docs/notebook/probes/direct_flag.py MODEL OPEN [--steps 5]

The ego's rows of a present set. The scalings are a diagnostic of the head's blind spot, not an
estimator: they are read on the set they score. The last line is the JSON.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from causal_predict_ros.constants import DIRECT_CAUSAL, INDIRECT_CAUSAL, NON_CAUSAL
from causal_predict_ros.evaluation.metrics import scene_forecasts
from causal_predict_ros.model.predictor import Predictor
from causal_predict_ros.sim.prior import prior_effects
from causal_predict_ros.sim.scene_set import load_scenes

sys.path.insert(0, str(Path(__file__).resolve().parent))
from prior_memory import alone_scores  # noqa: E402  (a probe beside this one)

CATEGORIES = {"non-causal": NON_CAUSAL, "direct causal": DIRECT_CAUSAL, "indirect causal": INDIRECT_CAUSAL}


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("model")
    ap.add_argument("open_area")
    ap.add_argument("--steps", type=int, default=5)
    args = ap.parse_args(argv)
    scenes = load_scenes(args.open_area)
    B, N = scenes.past.shape[:2]
    est = np.zeros((B, N, N))                                       # the ego's row of each scene's matrix
    est[:, 0] = scene_forecasts(Predictor.load(args.model, threads=1), scenes, np.arange(B), True)[1]
    looks_direct = prior_effects(scenes.past.astype(np.float64), 4, args.steps)[..., 3] > 0.5
    assert scenes.effects is not None and scenes.category is not None
    true, cat = scenes.effects[:, 0], scenes.category[:, 0]
    pair = np.isfinite(true) & scenes.present
    pair[:, 0] = False
    c, d = cat[pair], looks_direct[:, 0][pair]
    out: dict = {"model": args.model, "data": args.open_area,
                 "looks_direct": {name: {"pairs": int((c == code).sum()), "share": float(d[c == code].mean())}
                                  for name, code in CATEGORIES.items()}}
    keys = {"ace_nc": "ace_nc", "dc_vs_zero": "dc_over_zero", "ic_vs_zero": "ic_over_zero"}
    out["scaled"] = {}
    for s in (1.0, 1.2, 1.5, 2.0):
        scored = alone_scores(np.where(looks_direct, est, est * s), scenes)
        out["scaled"][f"{s:g}"] = {k: scored[v] for k, v in keys.items()}
    for name, v in out["looks_direct"].items():
        print(f"{name}: {v['pairs']} pairs, {100 * v['share']:.0f}% look direct")
    for s, v in out["scaled"].items():
        print(f"indirect-looking estimates x{s}: ACE-NC {v['ace_nc']:.4f} ACE-DC {v['dc_vs_zero']:.3f}x "
              f"ACE-IC {v['ic_vs_zero']:.3f}x")
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1:])
