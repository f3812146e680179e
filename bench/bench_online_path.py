"""The predictor node's per-frame work without ROS: each stage of the online path, timed alone.

30 walkers at 0.15 people/m² bouncing in their square (bench_nodes' crowd), one frame every 0.1 s:
history update and window, the forecast stage (one forward pass), the effects stage (removal pass and
categories), table packing. Torch threads as the node's default (1 per worker). Memory over a long
run is bench_nodes.py --soak's job (the real node processes).

    .venv/bin/python bench/bench_online_path.py [--model synthetic_ranking_present] [--threads 1]
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from bench_labels import machine
from bench_predict import BouncingCrowd
from causal_predict_ros import Predictor
from causal_predict_ros.io import crowd as tables
from causal_predict_ros.io import table
from causal_predict_ros.tracking.online import OnlinePredictor


def per_frame(predictor, n: int = 30) -> dict:
    online = OnlinePredictor(predictor)
    walkers = BouncingCrowd(n, seed=n)
    times = {"history_ms": [], "forecast_ms": [], "effects_ms": [], "pack_ms": []}
    for k in range(160):
        a = time.perf_counter()
        window = online.add(1000.0 + 0.1 * k, np.arange(1, n + 1), walkers.pos)
        b = time.perf_counter()
        walkers.step()
        if k < 40 or k % 2:
            continue
        online.forecast(window)
        c = time.perf_counter()
        r = online.predict(window)
        d = time.perf_counter()
        table.pack(table.FORECASTS, tables.forecast_columns(r.ids, r.forecasts))
        table.pack(table.EFFECTS, tables.effect_columns(r.ids, r.positions, r.effects, r.category))
        e = time.perf_counter()
        for key, v in zip(times, (b - a, c - b, d - c, e - d)):
            times[key].append(v * 1000)
    return {k: {"median": float(np.median(v)), "p95": float(np.percentile(v, 95))} for k, v in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="synthetic_ranking_present")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("docs/benchmarks/online_path.json"))
    args = ap.parse_args()
    predictor = Predictor.load(args.model, threads=args.threads)
    result = {"model": args.model, "torch_threads": args.threads, "machine": machine(),
              "per_frame_30_agents": per_frame(predictor)}
    print(json.dumps(result["per_frame_30_agents"]), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
