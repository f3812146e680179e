"""Probe: the prior with the learned heading rule, its network multiplied by einsum (as shipped) or by a
BLAS matmul, in turns, on numba's default threads: a BLAS call's spinning worker threads take the
cores from the rollout's numba threads that follow it.

    .venv/bin/python docs/notebook/probes/heading_blas.py [--agents 30 40] [--repeats 7]

The crowds are bench/bench_predict.py's (``crowd``, the same seed and order as its ``--compare``).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "bench"))
from bench_predict import crowd  # noqa: E402
from causal_predict_ros import Predictor  # noqa: E402
from causal_predict_ros.sim import headings  # noqa: E402

SHIPPED_MLP = headings.mlp


def matmul_mlp(x, weights):
    for k in range(0, len(weights), 2):
        x = x @ weights[k].T + weights[k + 1]
        if k + 2 < len(weights):
            x = np.maximum(x, 0.0)
    x = x + np.array([1.0, 0.0], x.dtype)
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-6)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--agents", type=int, nargs="+", default=[30, 40])
    ap.add_argument("--crowds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    p = Predictor.load("synthetic_effect_head", threads=1)
    settings = p.model.prior_settings()
    rng = np.random.default_rng(0)
    print(f"numba threads {numba.get_num_threads()}")
    for n in args.agents:
        for h in [crowd(n, rng) for _ in range(args.crowds)]:
            times = {"einsum": [], "matmul": []}
            for _ in range(args.repeats):
                for name, mlp in (("einsum", SHIPPED_MLP), ("matmul", matmul_mlp)):
                    headings.mlp = mlp
                    start = time.perf_counter()
                    settings.effects(h[None])
                    times[name].append(1000 * (time.perf_counter() - start))
            headings.mlp = SHIPPED_MLP
            print(f"{n} agents: prior median einsum {np.median(times['einsum'][1:]):.1f} ms, "
                  f"matmul {np.median(times['matmul'][1:]):.1f} ms", flush=True)


if __name__ == "__main__":
    main()
