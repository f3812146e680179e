"""What the predictor node's per-frame limits bound: time and peak memory of one forecast pass and of one
removal pass against the number of agents, each size in a fresh process (peak resident size is a
process-wide high-water mark, so sizes cannot share one).

``max_agents`` bounds the forecast pass and ``max_effect_agents`` the removal pass (tracking/online.py);
their defaults are chosen from this table: the largest sizes whose worst case (a tight crowd) stays
within a sensor period for forecasts, and within a few hundred ms and MB for effects.

    .venv/bin/python bench/bench_limits.py [--model synthetic_ranking_present] [--out docs/benchmarks/limits.json]
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from bench_labels import machine

FORECAST_SIZES = (12, 50, 100, 150, 200)
EFFECT_SIZES = (20, 30, 40, 50, 60)
DENSITIES = (0.4, 0.04)     # people per square metre: a dense crowd, a sparse one
CALLS = 5


def measure(model: str, mode: str, n: int, density: float) -> dict:
    """Median seconds of CALLS passes on n agents, and the process's peak resident MB (run in a child)."""
    from causal_predict_ros import Predictor
    p = Predictor.load(model, threads=1)
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    rng = np.random.default_rng(n)
    side = np.sqrt(n / density)
    seconds = []
    for _ in range(CALLS):
        start = rng.uniform(-side / 2, side / 2, (n, 1, 2))
        history = start + np.cumsum(rng.normal(0, 0.3, (n, 8, 2)), axis=1)
        t = time.perf_counter()
        p.predict(history, effects=mode == "effects")
        seconds.append(time.perf_counter() - t)
    return {"mode": mode, "agents": n, "density_per_m2": density,
            "median_ms": round(1000 * float(np.median(seconds)), 1), "loaded_mb": round(base),
            "peak_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="synthetic_ranking_present")
    ap.add_argument("--out", type=Path, default=Path("docs/benchmarks/limits.json"))
    ap.add_argument("--one", nargs=3, metavar=("MODE", "N", "DENSITY"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(measure(args.model, args.one[0], int(args.one[1]), float(args.one[2]))))
        return
    rows = []
    for mode, sizes in (("forecasts", FORECAST_SIZES), ("effects", EFFECT_SIZES)):
        for n in sizes:
            for density in DENSITIES:
                out = subprocess.run([sys.executable, __file__, "--model", args.model, "--one", mode, str(n),
                                      str(density)], capture_output=True, text=True, check=True)
                rows.append(json.loads(out.stdout))
                print(rows[-1], flush=True)
    args.out.write_text(json.dumps({"machine": machine(), "model": args.model, "calls_per_size": CALLS,
                                    "threads": 1, "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
