"""Probe: a head's estimates of the pairs the prior's fourth channel calls not direct, times s: the
scorecard of the ego's rows of present sets at several s, each set's estimates computed once.

    NUMBA_NUM_THREADS=1 .venv/bin/python docs/notebook/probes/indirect_scale_sets.py MODEL SET... \
        [--scales 1 1.1 1.2 1.3] --out F.json

A post-hoc move along the head's trade between non-causal and indirect-causal error (the pairs that
look alike: a neighbour i never had, causal through a third agent or not at all), read on the sets
it scores: a diagnostic, not an estimator (docs/notebook/2026-12-21-head-trade.md).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from causal_predict_ros.constants import EGO, PRIOR_CHANNELS
from causal_predict_ros.evaluation.metrics import against_zero, scene_forecasts
from causal_predict_ros.files import write_json
from causal_predict_ros.model.predictor import Predictor
from causal_predict_ros.sim.prior import prior_effects
from causal_predict_ros.sim.scene_set import load_scenes


def sweep(predictor: Predictor, data: Path, scales) -> dict[float, dict]:
    scenes = load_scenes(data)
    assert scenes.effects is not None and scenes.category is not None and scenes.removal == "present"
    _, est = scene_forecasts(predictor, scenes, np.arange(len(scenes)), True)
    steps = predictor.model.cfg.effect_prior_steps
    direct = prior_effects(scenes.past.astype(np.float64), PRIOR_CHANNELS, steps)[:, EGO, :, -1] > 0.5
    true = scenes.effects[:, EGO].astype(np.float64)
    pair = np.isfinite(true) & np.isfinite(est)
    t, e, d, c = true[pair], est[pair], direct[pair], scenes.category[:, EGO][pair]
    return {float(s): against_zero(t, np.where(d, e, e * s), c) for s in scales}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("model")
    ap.add_argument("sets", type=Path, nargs="+")
    ap.add_argument("--scales", type=float, nargs="+", default=[1.0, 1.1, 1.2, 1.3])
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    predictor = Predictor.load(args.model, threads=1)
    assert predictor.model.cfg.effect_prior == PRIOR_CHANNELS, "a head reading the who-looks-direct channel"
    out: dict = {"model": args.model, "sets": {}}
    for data in args.sets:
        results = sweep(predictor, data, args.scales)
        out["sets"][str(data)] = {f"{s:g}": r for s, r in results.items()}
        print(data, " ".join(f"x{s:g}: NC {r['ace_nc']:.4f} IC {r['ic_vs_zero']:.3f}x AUC {r['auc']:.4f}"
                             for s, r in results.items()), flush=True)
    write_json(args.out, json.loads(json.dumps(out, default=float)))


if __name__ == "__main__":
    main()
