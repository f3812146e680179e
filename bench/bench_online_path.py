"""The predictor node's per-frame work without ROS, and its memory in the main thread and in a worker.

1. Time per frame of the online path (tracking/online.py) for 30 walkers at 0.15 people/m² bouncing in
   their square (bench_nodes' crowd): history update and window, prediction with effects and categories,
   table packing.
2. Resident memory over ``--frames`` frames of the live open-area crowd, running the same path in the
   main thread and then in a worker thread (as the node does).

    .venv/bin/python bench/bench_online_path.py --model runs/baseline/best.pt [--frames 2000]
"""
from __future__ import annotations

import argparse
import json
import threading
import time
from pathlib import Path

import numpy as np

from bench_predict import BouncingCrowd
from causal_predict_ros import Predictor
from causal_predict_ros.io import crowd as tables
from causal_predict_ros.io import table
from causal_predict_ros.sim.live import LiveCrowd
from causal_predict_ros.tracking.online import OnlinePredictor


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def per_frame(predictor, n: int = 30) -> dict:
    online = OnlinePredictor(predictor)
    walkers = BouncingCrowd(n, seed=n)
    times = {"history_ms": [], "predict_ms": [], "pack_ms": []}
    for k in range(160):
        a = time.perf_counter()
        window = online.add(1000.0 + 0.1 * k, np.arange(1, n + 1), walkers.pos)
        b = time.perf_counter()
        walkers.step()
        if k < 40 or k % 2:
            continue
        r = online.predict(window)
        c = time.perf_counter()
        table.pack(table.FORECASTS, tables.forecast_columns(r.ids, r.forecasts))
        table.pack(table.EFFECTS, tables.effect_columns(r.ids, r.positions, r.effects, r.category))
        d = time.perf_counter()
        for key, v in zip(times, (b - a, c - b, d - c)):
            times[key].append(v * 1000)
    return {k: {"median": float(np.median(v)), "p95": float(np.percentile(v, 95))} for k, v in times.items()}


def memory(predictor, frames: int, in_thread: bool) -> list:
    live = LiveCrowd("open_area", 0, tick=0.4)
    online = OnlinePredictor(predictor)
    samples = []

    def run():
        for k in range(frames):
            live.step()
            ids, pos, _ = live.tracks()
            online.predict(online.add(1000.0 + live.time, ids, pos))
            if k % 250 == 0 or k == frames - 1:
                samples.append([k, round(rss_mb(), 1)])
    if in_thread:
        t = threading.Thread(target=run)
        t.start()
        t.join()
    else:
        run()
    return samples


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="synthetic_ranking_present")
    ap.add_argument("--frames", type=int, default=2000)
    ap.add_argument("--out", type=Path, default=Path("docs/benchmarks/online_path.json"))
    args = ap.parse_args()
    predictor = Predictor.load(args.model, threads=2)
    result = {"model": args.model, "per_frame_30_agents": per_frame(predictor)}
    print(json.dumps(result["per_frame_30_agents"]), flush=True)
    result["rss_mb_main_thread"] = memory(predictor, args.frames, in_thread=False)
    result["rss_mb_worker_thread"] = memory(predictor, args.frames, in_thread=True)
    print(json.dumps({k: v for k, v in result.items() if k.startswith("rss")}), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
