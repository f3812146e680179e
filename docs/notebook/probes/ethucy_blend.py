"""Probe: the shipped ETH-UCY forecasters blended with each other and with constant velocity, per fold.

    .venv/bin/python docs/notebook/probes/ethucy_blend.py data/ethucy [--threads 2]

For each held-out scene: the fold's `ethucy_<fold>_baseline` and `_ranking` models, the mean of the two
forecasts, and each forecast (and that mean) blended with constant velocity, w * model + (1 - w) * CV,
w chosen on the fold's val/ (never test) from a grid. Every complete agent of every window once (the
protocol of `causal-predict ethucy experiments`, metrics.all_agent_scores). The last line is the JSON.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from causal_predict_ros.ethucy.folds import FOLDS
from causal_predict_ros.evaluation.metrics import constant_velocity, displacement
from causal_predict_ros.model.predictor import Predictor
from causal_predict_ros.sim.scene_set import load_scenes

WEIGHTS = np.round(np.arange(0.0, 1.01, 0.1), 2)


def forecasts(predictors: dict, scenes, chunk: int = 32) -> tuple[dict, np.ndarray]:
    """Each predictor's forecasts and constant velocity's, for every complete agent, and their futures."""
    out: dict[str, list] = {name: [] for name in (*predictors, "cv")}
    futures = []
    order = np.argsort(scenes.sizes(), kind="stable")
    for i in range(0, len(order), chunk):
        idx = order[i:i + chunk]
        past, future = scenes.past[idx], scenes.future[idx]
        complete = np.isfinite(past).all((-1, -2)) & np.isfinite(future).all((-1, -2))
        for name, p in predictors.items():
            out[name].append(p.forecast(past)[complete])
        out["cv"].append(constant_velocity(past[..., -1, :], past[..., -2, :])[complete])
        futures.append(future[complete])
    return {k: np.concatenate(v) for k, v in out.items()}, np.concatenate(futures)


def scores(f: np.ndarray, future: np.ndarray) -> tuple[float, float]:
    ade, fde = displacement(f, future)
    return float(ade.mean()), float(fde.mean())


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("data", type=Path)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    result = {}
    for fold in FOLDS:
        predictors = {m: Predictor.load(f"ethucy_{fold}_{m}", threads=args.threads) for m in ("baseline", "ranking")}
        split = {s: forecasts(predictors, load_scenes(args.data / fold / s, with_counterfactuals=False,
                                                      one_per_window=True)) for s in ("val", "test")}
        rows = {}
        for name in ("baseline", "ranking", "mean"):
            pick = (lambda f: (f["baseline"] + f["ranking"]) / 2) if name == "mean" else (lambda f, n=name: f[n])
            (fv, yv), (ft, yt) = split["val"], split["test"]
            val = [scores(w * pick(fv) + (1 - w) * fv["cv"], yv)[0] for w in WEIGHTS]
            w = float(WEIGHTS[int(np.argmin(val))])
            rows[name] = {"test": scores(pick(ft), yt), "blend_w": w,
                          "blend_test": scores(w * pick(ft) + (1 - w) * ft["cv"], yt)}
        rows["cv"] = {"test": scores(split["test"][0]["cv"], split["test"][1])}
        result[fold] = rows
        print(fold, {k: (round(v["test"][0], 3), v.get("blend_w"),
                         round(v["blend_test"][0], 3) if "blend_test" in v else None)
                     for k, v in rows.items()}, flush=True)
    def average(key: str) -> dict:
        return {k: np.mean([result[f][k][key] for f in FOLDS], axis=0).tolist()
                for k in ("baseline", "ranking", "mean")}
    avg, avg_blend = average("test"), average("blend_test")
    print("average", avg, "blended", avg_blend)
    print(json.dumps({"folds": result, "average": avg, "average_blended": avg_blend}))


if __name__ == "__main__":
    main(sys.argv[1:])
