"""Probe: ETH-UCY test ADE/FDE of the shipped fold models with each forecast averaged with the forecast of
the scene's mirror image (y -> -y, mirrored back), against the plain forecast. The models see each
moving agent in its own frame, so turning a scene changes little; mirroring it does.

    .venv/bin/python docs/notebook/probes/mirror_forecast.py data/ethucy [--methods ranking baseline] [--runs DIR]

``--runs DIR``: the models DIR/<fold>/<method>_100_s0/best.pt of an `ethucy experiments` run instead.
"""
import argparse
import json

import numpy as np

from causal_predict_ros.evaluation.metrics import all_agent_scores
from causal_predict_ros.model.predictor import Predictor
from causal_predict_ros.sim.scene_set import load_scenes

MIRROR = np.array([1.0, -1.0])
FOLDS = ("eth", "hotel", "univ", "zara1", "zara2")


class Mirrored(Predictor):
    def forecast(self, histories, agent=None):
        return 0.5 * (super().forecast(histories, agent) + super().forecast(histories * MIRROR, agent) * MIRROR)


ap = argparse.ArgumentParser()
ap.add_argument("data")
ap.add_argument("--methods", nargs="+", default=["ranking", "baseline"])
ap.add_argument("--runs")
args = ap.parse_args()
out: dict = {}
for method in args.methods:
    for fold in FOLDS:
        name = f"{args.runs}/{fold}/{method}_100_s0/best.pt" if args.runs else f"ethucy_{fold}_{method}"
        base = Predictor.load(name, threads=1)
        scenes = load_scenes(f"{args.data}/{fold}/test", with_counterfactuals=False, one_per_window=True)
        plain = all_agent_scores(base, scenes)
        mirrored = all_agent_scores(Mirrored(base.model, base.metadata, base.estimator), scenes)
        out.setdefault(method, {})[fold] = {"plain": plain, "mirrored": mirrored}
        print(f"{method} {fold}: {plain['ade']:.3f}/{plain['fde']:.3f} -> {mirrored['ade']:.3f}/{mirrored['fde']:.3f}",
              flush=True)
    for kind in ("plain", "mirrored"):
        ade = np.mean([out[method][f][kind]["ade"] for f in FOLDS])
        fde = np.mean([out[method][f][kind]["fde"] for f in FOLDS])
        print(f"{method} average {kind}: {ade:.3f}/{fde:.3f}", flush=True)
print(json.dumps(out))
