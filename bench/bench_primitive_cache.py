"""oneDNN's primitive cache against the removal pass: peak memory and time per pass with the cache at its
default (1,024 primitives), at 64 and off, on the frames of a simulated bag; and the forecast pass, which
keeps the cache (model/allocator.py ``no_primitive_cache``). Each setting in a fresh process, since
oneDNN reads its capacity once.

    .venv/bin/python bench/bench_primitive_cache.py [--minutes 1] [--out docs/benchmarks/primitive_cache.json]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from bench_bags import write_crowd_bag
from bench_labels import machine

CHILD = """
import os, resource, sys, time
import numpy as np
mode, capacity, bag = sys.argv[1:4]
if capacity != "default":
    os.environ["ONEDNN_PRIMITIVE_CACHE_CAPACITY"] = capacity
from causal_predict_ros.bags import bagio, formats
from causal_predict_ros.bags.convert import stamp_of
from causal_predict_ros.model.predictor import Predictor
from causal_predict_ros.tracking.online import OnlinePredictor
online = OnlinePredictor(Predictor.load("synthetic_ranking_present", threads=1), effects=True)
seconds = []
with bagio.open_bag(bag) as reader:
    track = [c for c in reader.connections if c.topic == bagio.TRACKS_TOPIC]
    for k, (conn, _, msg) in enumerate(bagio.messages(reader, track)):
        header, ids, pos = formats.read_frame(conn.msgtype, msg)
        window = online.add(stamp_of(header), ids, pos)
        if mode == "forecasts" or k % 4 == 0:       # removal passes at 2.5 Hz, as the ground truth comes
            t = time.perf_counter()
            online.forecast(window) if mode == "forecasts" else online.predict(window)
            seconds.append(time.perf_counter() - t)
print(float(np.median(seconds[10:])) * 1000, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=1.0)
    ap.add_argument("--out", type=Path, default=Path("docs/benchmarks/primitive_cache.json"))
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "crowd"
        most = write_crowd_bag(bag, args.minutes)
        for mode in ("effects", "forecasts"):
            for capacity in ("default", "64", "0"):
                out = subprocess.run([sys.executable, "-c", CHILD, mode, capacity, str(bag)], capture_output=True,
                                     text=True, check=True).stdout.split()
                rows.append({"pass": mode, "cache_capacity": capacity, "median_ms": round(float(out[0]), 1),
                             "peak_mb": round(float(out[1]))})
                print(rows[-1], flush=True)
    args.out.write_text(json.dumps({"machine": machine(), "minutes": args.minutes, "most_agents": most,
                                    "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
