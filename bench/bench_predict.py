"""Latency of ``Predictor.predict`` with the full effect matrix, against the naive loop.

Both are timed in turns (interleaved), so the ratio is fair on a host whose speed drifts, on several
crowds per size (the speed-up reported is the median of the per-crowd ratios, each also listed). The naive
loop runs one forward pass for the factual scene and one per removed agent (the agent's
history deleted from the input), which is what the effect definition literally asks for. Both run in
the same process, with torch's intra-op thread count set explicitly (default 2, the robot's budget).

    .venv/bin/python bench/bench_predict.py --model models/synthetic_ranking.pt [--threads 2] [--counts]
    .venv/bin/python bench/bench_predict.py --layouts     # dense against sparse removal encoder
    .venv/bin/python bench/bench_predict.py --allocator   # freed memory retained (the default) or not
    .venv/bin/python bench/bench_predict.py --compare OTHER.pt   # two models' latency, in turns
    .venv/bin/python bench/bench_predict.py --counts --radii 3 1.5   # the counts with a smaller reach
    .venv/bin/python bench/bench_predict.py --agents 10 --crowds 15 --out F   # one size, more crowds
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

from bench_labels import machine
from causal_predict_ros import Predictor
from causal_predict_ros.constants import FRAME_DT
from causal_predict_ros.model import removal
from causal_predict_ros.model.autobots import Forecaster


def crowd(n: int, rng, density: float = 0.15) -> np.ndarray:
    """n walkers at about ``density`` people per square metre, 8 steps of 0.4 s at 1-1.4 m/s."""
    side = np.sqrt(n / density)
    start = rng.uniform(-side / 2, side / 2, (n, 2))
    heading = rng.uniform(0, 2 * np.pi, n)
    speed = rng.uniform(1.0, 1.4, n)
    vel = np.stack([np.cos(heading), np.sin(heading)], -1) * speed[:, None] * FRAME_DT
    return start[:, None] + vel[:, None] * np.arange(-7, 1)[None, :, None]


class BouncingCrowd:
    """crowd(n) walking on at 0.1 s steps, bouncing off the walls of the square it starts in, so that the
    density stays the same however long a benchmark runs."""

    def __init__(self, n: int, seed: int):
        h = crowd(n, np.random.default_rng(seed))
        self.half = np.sqrt(n / 0.15) / 2
        self.pos = np.clip(h[:, -1], -self.half, self.half)
        self.vel = (h[:, -1] - h[:, -2]) / FRAME_DT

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


def layouts(predictor: Predictor, repeats: int) -> list[dict]:
    """The removal pass with its dense and its sparse encoder, in turns, over crowds of several sizes
    and densities: the evidence behind removal.DENSE_MAX_IDLE_PAIRS."""
    rng, rows = np.random.default_rng(1), []
    for n in (6, 10, 15, 20, 30):
        for density in (0.05, 0.15, 0.4):
            hist, valid, _ = predictor._tensors(crowd(n, rng, density)[None])

            def run(dense, hist=hist, valid=valid):
                def call():
                    with torch.inference_mode():
                        return removal.removal_effects(predictor.model, hist, valid, dense=dense)
                return call
            idle = (n + 1) * n - int((run(None)()[1] != 0).sum()) - n    # unchanged = zero effect, factual row aside
            dense, sparse = (float(np.median(t)) for t in interleaved([run(True), run(False)], repeats))
            rows.append({"agents": n, "density_per_m2": density, "idle_pairs_upper_bound": idle,
                         "dense_median_ms": round(dense, 2), "sparse_median_ms": round(sparse, 2),
                         "dense_over_sparse": round(dense / sparse, 3)})
            print(json.dumps(rows[-1]), flush=True)
    return rows


def allocator_child(model: str, threads: int, retain: bool, repeats: int) -> dict:
    """One process's effects and naive-loop medians, and page faults per predict, under one setting."""
    predictor = Predictor.load(model, threads=threads, retain_memory=retain)
    rng, out = np.random.default_rng(0), {"retain_memory": retain}
    for n in (10, 30):
        h = crowd(n, rng)
        batched, loop = interleaved([lambda h=h: predictor.predict(h), lambda h=h: naive(predictor, h)], repeats)
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        for _ in range(repeats):
            predictor.predict(h)
        faults = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / repeats
        out[str(n)] = {"effects_median_ms": round(float(np.median(batched)), 2),
                       "naive_loop_median_ms": round(float(np.median(loop)), 2),
                       "speedup_vs_naive": round(float(np.median(loop) / np.median(batched)), 2),
                       "page_faults_per_predict": round(faults, 1)}
    return out


def allocator(args) -> dict:
    """The allocator setting can only be chosen once per process: fresh processes, alternating.
    Returns every process's numbers and, per setting and crowd size, their medians."""
    rows = []
    for _ in range(args.rounds):
        for retain in (False, True):
            cmd = [sys.executable, __file__, "--model", args.model, "--threads", str(args.threads),
                   "--repeats", str(args.repeats), "--allocator-child", "retain" if retain else "default"]
            rows.append(json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout))
            print(json.dumps(rows[-1]), flush=True)
    summary = {}
    for retain in (False, True):
        for n in ("10", "30"):
            picked = [r[n] for r in rows if r["retain_memory"] == retain]
            summary[f"{'retained' if retain else 'default'}_{n}_agents"] = {
                k: float(np.median([p[k] for p in picked])) for k in picked[0]}
    return {"median_over_processes": summary, "processes": rows}


def compare(predictor: Predictor, other: Predictor, args, rng) -> list[dict]:
    """Two models' latency, with and without effects, in turns in one process (a drifting host
    affects both alike): the ratio other / predictor per crowd."""
    rows = []
    for n in args.agents:
        for h in [crowd(n, rng) for _ in range(args.crowds)]:
            times = interleaved([lambda h=h: predictor.predict(h), lambda h=h: other.predict(h),
                                 lambda h=h: predictor.predict(h, effects=False),
                                 lambda h=h: other.predict(h, effects=False)], args.repeats)
            a, b, fa, fb = (float(np.median(t)) for t in times)
            rows.append({"agents": n, "effects_median_ms": [round(a, 2), round(b, 2)],
                         "forecasts_only_median_ms": [round(fa, 2), round(fb, 2)],
                         "effects_ratio": round(b / a, 3), "forecasts_only_ratio": round(fb / fa, 3)})
            print(json.dumps(rows[-1]), flush=True)
    return rows


def speedups(predictor: Predictor, args, rng) -> list[dict]:
    """The headline numbers: predict with effects against the naive loop, several crowds per size."""
    rows = []
    for n in args.agents:
        # Several crowds per size: how many pairs a removal changes, hence the ratio, depends on the crowd.
        crowds = [crowd(n, rng) for _ in range(args.crowds)]
        batched, loop, ratios, check = [], [], [], 0.0
        for h in crowds:
            b, naive_ms = interleaved([lambda h=h: predictor.predict(h), lambda h=h: naive(predictor, h)], args.repeats)
            batched.append(b)
            loop.append(naive_ms)
            ratios.append(float(np.median(naive_ms) / np.median(b)))
            check = max(check, float(np.nanmax(np.abs(predictor.predict(h).effects - naive(predictor, h)))))
        batched, loop = np.concatenate(batched), np.concatenate(loop)
        forecasts_only = timed(lambda first=crowds[0]: predictor.predict(first, effects=False), args.repeats)
        rows.append({"agents": n, "crowds": args.crowds, "effects_median_ms": float(np.median(batched)),
                     "effects_p95_ms": float(np.percentile(batched, 95)),
                     "naive_loop_median_ms": float(np.median(loop)),
                     "speedup_vs_naive": float(np.median(ratios)),
                     "speedup_vs_naive_per_crowd": [round(r, 2) for r in ratios],
                     "forecasts_only_median_ms": float(np.median(forecasts_only)),
                     "max_effect_difference_m": check,
                     "parts_mean_ms": parts(predictor, crowds[0], args.repeats)})
        print(json.dumps(rows[-1]), flush=True)
    return rows


def write(path: Path, args, **fields) -> None:
    """One benchmark file: what ran where, then the fields."""
    head = {"model": args.model, "social_radius": args.radii or "the model's", "torch_threads": args.threads,
            "torch": torch.__version__, "machine": machine()}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({**head, **fields}, indent=2) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="models/synthetic_ranking.pt")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=30, help="calls of each, per crowd")
    ap.add_argument("--crowds", type=int, default=5, help="crowds per size; the speed-up is their median")
    ap.add_argument("--agents", type=int, nargs="+", default=[10, 30, 60], metavar="N", help="crowd sizes")
    ap.add_argument("--counts", action="store_true",
                    help="only the host-independent counts (rows decoded, operator events), to --out")
    ap.add_argument("--layouts", action="store_true",
                    help="only dense against sparse removal encoder over crowd sizes and densities, to --out")
    ap.add_argument("--allocator", action="store_true",
                    help="only retained against default freed memory, in alternating processes, to --out")
    ap.add_argument("--compare", metavar="OTHER_MODEL",
                    help="only --model against this model, latency in turns (lists are [model, other]), to --out")
    ap.add_argument("--radii", type=float, nargs="+", metavar="M",
                    help="run --model's weights with these social radii, one per encoder layer (with --counts: "
                         "how much a smaller reach would save)")
    ap.add_argument("--rounds", type=int, default=3, help="processes per allocator setting")
    ap.add_argument("--allocator-child", choices=("retain", "default"), help=argparse.SUPPRESS)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    if args.allocator_child:
        print(json.dumps(allocator_child(args.model, args.threads, args.allocator_child == "retain", args.repeats)))
        return
    if args.allocator:
        write(args.out or Path("docs/benchmarks/predict_allocator.json"), args, **allocator(args))
        return
    predictor = Predictor.load(args.model, threads=args.threads)
    if args.radii:
        # The same weights with other social radii: the work a removal pass does, not a trained model's.
        model = Forecaster(dataclasses.replace(predictor.model.cfg, social_radius=tuple(args.radii)))
        model.load_state_dict(predictor.model.state_dict())
        predictor = Predictor(model, predictor.metadata)
    rng = np.random.default_rng(0)
    if args.compare:
        write(args.out or Path("docs/benchmarks/predict_models.json"), args, other_model=args.compare,
              results=compare(predictor, Predictor.load(args.compare, threads=args.threads), args, rng))
    elif args.counts:
        rows = [counts(predictor, crowd(n, rng)) for n in args.agents]
        print("\n".join(json.dumps(r) for r in rows))
        write(args.out or Path("docs/benchmarks/predict_counts.json"), args, results=rows)
    elif args.layouts:
        write(args.out or Path("docs/benchmarks/predict_layouts.json"), args,
              dense_max_idle_pairs=removal.DENSE_MAX_IDLE_PAIRS, results=layouts(predictor, args.repeats))
    else:
        write(args.out or Path("docs/benchmarks/predict.json"), args, results=speedups(predictor, args, rng))


if __name__ == "__main__":
    main()
