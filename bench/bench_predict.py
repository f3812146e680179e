"""Latency of ``Predictor.predict`` with the full effect matrix, against the naive loop.

Both are timed in turns (interleaved), so the ratio is fair on a host whose speed drifts. The naive
loop runs one forward pass for the factual scene and one per removed agent (the agent's
history deleted from the input), which is what the effect definition literally asks for. Both run in
the same process, with torch's intra-op thread count set explicitly (default 2, the robot's budget).

    .venv/bin/python bench/bench_predict.py --model models/synthetic_ranking.pt [--threads 2] [--counts]
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from bench_labels import machine
from causal_predict_ros import Predictor


def crowd(n: int, rng) -> np.ndarray:
    """n walkers at about 0.15 people per square metre, 8 steps of 0.4 s at 1-1.4 m/s."""
    side = np.sqrt(n / 0.15)
    start = rng.uniform(-side / 2, side / 2, (n, 2))
    heading = rng.uniform(0, 2 * np.pi, n)
    speed = rng.uniform(1.0, 1.4, n)
    vel = np.stack([np.cos(heading), np.sin(heading)], -1) * speed[:, None] * 0.4
    return start[:, None] + vel[:, None] * np.arange(-7, 1)[None, :, None]


class BouncingCrowd:
    """crowd(n) walking on at 0.1 s steps, bouncing off the walls of the square it starts in, so that the
    density stays the same however long a benchmark runs."""

    def __init__(self, n: int, seed: int):
        h = crowd(n, np.random.default_rng(seed))
        self.half = np.sqrt(n / 0.15) / 2
        self.pos = np.clip(h[:, -1], -self.half, self.half)
        self.vel = (h[:, -1] - h[:, -2]) / 0.4

    def step(self, dt: float = 0.1) -> None:
        self.pos = self.pos + self.vel * dt
        self.vel = np.where(np.abs(self.pos) > self.half, -self.vel, self.vel)
        self.pos = np.clip(self.pos, -self.half, self.half)


def naive(predictor: Predictor, h: np.ndarray) -> np.ndarray:
    base = predictor.predict(h, effects=False).forecasts
    n = len(h)
    eff = np.full((n, n), np.nan)
    for j in range(n):
        rest = np.r_[0:j, j + 1:n]
        f = predictor.predict(h[rest], effects=False).forecasts
        eff[rest, j] = np.linalg.norm(f - base[rest], axis=-1).mean(-1)
    return eff


def timed(fn, repeats: int) -> np.ndarray:
    fn()
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return np.array(out) * 1000


def interleaved(fns, repeats: int) -> list[np.ndarray]:
    """Times of each function, run in turns, so that a machine whose speed drifts (shared hosts do)
    affects them alike and their ratio stays fair."""
    for fn in fns:
        fn()
    times = [[] for _ in fns]
    for _ in range(repeats):
        for fn, out in zip(fns, times):
            t = time.perf_counter()
            fn()
            out.append(time.perf_counter() - t)
    return [np.array(t) * 1000 for t in times]


def parts(predictor: Predictor, h: np.ndarray, repeats: int) -> dict:
    """Mean ms per predict spent in each part of the removal pass, timed by wrapping the model's
    methods (a separate pass: the wrappers add a little time of their own)."""
    model, spent = predictor.model, {}
    wrapped = [(model, "inputs", "inputs"), (model, "decode", "decode")]
    wrapped += [(m, "forward", f"{kind}_{i}") for kind in ("temporal", "social")
                for i, m in enumerate(getattr(model, kind))]

    def timer(fn, key):
        def timed_fn(*a, **k):
            t = time.perf_counter()
            out = fn(*a, **k)
            spent[key] = spent.get(key, 0.0) + time.perf_counter() - t
            return out
        return timed_fn
    for obj, name, key in wrapped:
        setattr(obj, name, timer(getattr(obj, name), key))
    try:
        predictor.predict(h)
        spent.clear()
        t = time.perf_counter()
        for _ in range(repeats):
            predictor.predict(h)
        total = time.perf_counter() - t
    finally:
        for obj, name, _ in wrapped:
            delattr(obj, name)             # back to the class's method
    out = {k: v / repeats * 1000 for k, v in spent.items()}
    out["rest"] = total / repeats * 1000 - sum(out.values())
    return {k: round(v, 2) for k, v in out.items()}


def counts(predictor: Predictor, h: np.ndarray) -> dict:
    """What does not depend on the host: rows the removal pass decodes against the naive loop's, and
    the operator events (torch.profiler, nested ones included) of one call with and without effects."""
    from torch.profiler import profile
    model, rows = predictor.model, []
    decode = model.decode

    def counted(memory, pad):
        rows.append(memory.shape[2])
        return decode(memory, pad)
    model.decode = counted
    try:
        predictor.predict(h)
    finally:
        del model.decode
    events = {}
    for name, effects in (("with_effects", True), ("forecasts_only", False)):
        with profile() as prof:
            predictor.predict(h, effects=effects)
        events[name] = sum(e.count for e in prof.key_averages())
    n = len(h)
    return {"agents": n, "variant_agent_pairs": (n + 1) * n, "rows_decoded": int(rows[0]),
            "naive_rows_decoded": n * n, "operator_events": events}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="models/synthetic_ranking.pt")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--counts", action="store_true",
                    help="only the host-independent counts (rows decoded, operator events), to --out")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    predictor = Predictor.load(args.model, threads=args.threads)
    rng = np.random.default_rng(0)
    if args.counts:
        out = args.out or Path("docs/benchmarks/predict_counts.json")
        rows = [counts(predictor, crowd(n, rng)) for n in (10, 30, 60)]
        print("\n".join(json.dumps(r) for r in rows))
        out.write_text(json.dumps({"model": args.model, "torch": torch.__version__, "results": rows}, indent=2) + "\n")
        return
    args.out = args.out or Path("docs/benchmarks/predict.json")
    rows = []
    for n in (10, 30, 60):
        h = crowd(n, rng)
        batched, loop = interleaved([lambda: predictor.predict(h), lambda: naive(predictor, h)], args.repeats)
        forecasts_only = timed(lambda: predictor.predict(h, effects=False), args.repeats)
        check = np.nanmax(np.abs(predictor.predict(h).effects - naive(predictor, h)))
        rows.append({"agents": n, "effects_median_ms": float(np.median(batched)),
                     "effects_p95_ms": float(np.percentile(batched, 95)),
                     "naive_loop_median_ms": float(np.median(loop)),
                     "speedup_vs_naive": float(np.median(loop) / np.median(batched)),
                     "forecasts_only_median_ms": float(np.median(forecasts_only)),
                     "max_effect_difference_m": float(check),
                     "parts_mean_ms": parts(predictor, h, args.repeats)})
        print(json.dumps(rows[-1]), flush=True)
    result = {"model": args.model, "torch_threads": args.threads, "torch": torch.__version__,
              "machine": machine(), "results": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
