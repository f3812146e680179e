"""Probe: walking speeds of the scored ETH-UCY agents per held-out scene against its fold's training
windows, and a fold model's test ADE by the agents' last observed speed, beside constant velocity's.

    .venv/bin/python docs/notebook/probes/ethucy_speeds.py data/ethucy [--fold eth] [--model ethucy_eth_baseline]

The question it answers: does a held-out scene walk faster than its training scenes, and is that where
the model loses? Per speed bin also: how far the forecast's heading at the last predicted step is off the
true one (median degrees, the model's and constant velocity's), and the model's ADE with each forecast
stretched along itself to the distance the agent really travelled (what is left once its speed is right).
"""
import argparse
import json

import numpy as np

from causal_predict_ros.constants import FRAME_DT
from causal_predict_ros.evaluation.metrics import constant_velocity, displacement
from causal_predict_ros.model.predictor import Predictor
from causal_predict_ros.sim.scene_set import load_scenes

FOLDS = ("eth", "hotel", "univ", "zara1", "zara2")
SPEED_BINS = ((0.0, 0.5), (0.5, 1.0), (1.0, 1.5), (1.5, 10.0))   # m/s, last observed step


def complete_agents(path):
    scenes = load_scenes(path, with_counterfactuals=False, one_per_window=True)
    ok = np.isfinite(scenes.past).all((-1, -2)) & np.isfinite(scenes.future).all((-1, -2))
    return scenes, ok


def speeds(past):
    return np.linalg.norm(past[:, -1] - past[:, -2], axis=-1) / FRAME_DT


def heading_error(a, b):
    """Degrees between displacement vectors a and b (..., 2)."""
    cos = (a * b).sum(-1) / np.maximum(np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1), 1e-9)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def summary(v):
    return {"agents": int(len(v)), "median": float(np.median(v)), "p90": float(np.percentile(v, 90)),
            "share_over_1_5": float((v > 1.5).mean())}


ap = argparse.ArgumentParser()
ap.add_argument("data")
ap.add_argument("--fold", default="eth")
ap.add_argument("--model", default=None, help="default: ethucy_<fold>_baseline")
args = ap.parse_args()
out: dict = {"test_speeds": {}, "by_speed": []}
for fold in FOLDS:
    scenes, ok = complete_agents(f"{args.data}/{fold}/test")
    out["test_speeds"][fold] = summary(speeds(scenes.past[ok]))
scenes, ok = complete_agents(f"{args.data}/{args.fold}/train")
out["train_speeds"] = summary(speeds(scenes.past[ok]))
scenes, ok = complete_agents(f"{args.data}/{args.fold}/test")
past, future = scenes.past[ok], scenes.future[ok]
forecast = Predictor.load(args.model or f"ethucy_{args.fold}_baseline", threads=2).forecast(scenes.past)[ok]
ade_model = displacement(forecast, future)[0]
ade_cv = displacement(constant_velocity(past[:, -1], past[:, -2]), future)[0]
travelled = np.linalg.norm(future[:, -1] - past[:, -1], axis=-1)
forecast_travel = np.linalg.norm(forecast[:, -1] - past[:, -1], axis=-1)
cv = constant_velocity(past[:, -1], past[:, -2])
heading_model = heading_error(forecast[:, -1] - past[:, -1], future[:, -1] - past[:, -1])
heading_cv = heading_error(cv[:, -1] - past[:, -1], future[:, -1] - past[:, -1])
stretch = (travelled / np.maximum(forecast_travel, 1e-3))[:, None, None]
ade_stretched = displacement(past[:, -1:] + (forecast - past[:, -1:]) * stretch, future)[0]
v = speeds(past)
for lo, hi in SPEED_BINS:
    m = (v >= lo) & (v < hi)
    if m.any():
        ratio = forecast_travel[m] / np.maximum(travelled[m], 1e-3)
        out["by_speed"].append({"speed": [lo, hi], "agents": int(m.sum()), "ade_model": float(ade_model[m].mean()),
                                "ade_constant_velocity": float(ade_cv[m].mean()),
                                "travel_ratio_median": float(np.median(ratio)),
                                "heading_error_model_deg": float(np.median(heading_model[m])),
                                "heading_error_constant_velocity_deg": float(np.median(heading_cv[m])),
                                "ade_model_stretched_to_true_travel": float(ade_stretched[m].mean())})
for fold, s in out["test_speeds"].items():
    print(f"{fold} test: median {s['median']:.2f} m/s, p90 {s['p90']:.2f}, over 1.5 m/s {s['share_over_1_5']:.0%}")
s = out["train_speeds"]
print(f"{args.fold} fold's training windows: median {s['median']:.2f} m/s, p90 {s['p90']:.2f}, "
      f"over 1.5 m/s {s['share_over_1_5']:.0%}")
for row in out["by_speed"]:
    print(f"speed {row['speed'][0]}-{row['speed'][1]} m/s: {row['agents']} agents, ADE {row['ade_model']:.3f} "
          f"(constant velocity {row['ade_constant_velocity']:.3f}), "
          f"forecast/true travel {row['travel_ratio_median']:.2f}, "
          f"heading off by {row['heading_error_model_deg']:.1f} deg "
          f"(constant velocity {row['heading_error_constant_velocity_deg']:.1f}), ADE stretched to the true travel "
          f"{row['ade_model_stretched_to_true_travel']:.3f}")
print(json.dumps(out))
