"""Counterfactual labelling throughput: our batched kernel against an RVO2-driven loop (pyrvo).

Both label the same open-area scenes with the same variants (the factual run plus one run per removed
agent, removal at the start, 20 frames), in one run of this script. RVO2 has no visibility constraint,
so the like-for-like comparison runs ours with visibility off; ours with visibility on (what datasets
use) is reported beside it.

    .venv/bin/python bench/bench_labels.py [--scenes 40] [--out docs/benchmarks/labels.json]
"""
from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numba
import numpy as np

from causal_predict_ros.constants import N_FRAMES
from causal_predict_ros.sim import rvo2_reference
from causal_predict_ros.sim.engine import Crowd
from causal_predict_ros.sim.labels import label
from causal_predict_ros.sim.params import SimParams
from causal_predict_ros.sim.scenarios import sample_batch


def machine() -> dict:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "numba": numba.__version__, "platform": platform.platform()}


def time_ours(crowd: Crowd, params: SimParams, threads: int, repeats: int = 3) -> float:
    numba.set_num_threads(threads)
    label(crowd.take(np.arange(2)), params)                     # compile / load the kernel first
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        label(crowd, params)
        best = min(best, time.perf_counter() - t)
    return best


def time_rvo2(pos, vel, goal, present, leader, params: SimParams) -> float:
    t = time.perf_counter()
    for s in range(len(pos)):
        rvo2_reference.rollout_rvo2(pos[s], vel[s], goal[s], present[s], leader[s], N_FRAMES, params)
        for j in np.flatnonzero(present[s]):
            keep = present[s].copy()
            keep[j] = False
            rvo2_reference.rollout_rvo2(pos[s], vel[s], goal[s], keep, leader[s], N_FRAMES, params)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("docs/benchmarks/labels.json"))
    args = ap.parse_args()
    if not rvo2_reference.available():
        raise SystemExit("pyrvo is not installed: `make venv` installs it")

    pos, vel, goal, present, leader = sample_batch("open_area", args.scenes, np.random.default_rng(args.seed))
    crowd = Crowd.from_arrays(pos, vel, goal, present, leader)
    plain, visible = SimParams(visibility=False), SimParams()
    sims = int(args.scenes + present.sum())

    rvo2_s = time_rvo2(pos, vel, goal, present, leader, plain)
    rows = {"rvo2_loop (pyrvo, 1 core)": rvo2_s}
    for threads in (1, 2):
        rows[f"ours, visibility off, {threads} thread(s)"] = time_ours(crowd, plain, threads)
        rows[f"ours, visibility on, {threads} thread(s)"] = time_ours(crowd, visible, threads)
    result = {
        "what": "counterfactual labelling of open-area scenes: factual + one re-simulation per agent, 20 frames",
        "scenes": args.scenes, "simulations": sims, "machine": machine(),
        "results": [{"engine": k, "seconds": round(v, 4), "scenes_per_s": round(args.scenes / v, 2),
                     "speedup_vs_rvo2_loop": round(rvo2_s / v, 2)} for k, v in rows.items()],
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    width = max(map(len, rows))
    print(f"{args.scenes} scenes, {sims} simulations of {N_FRAMES} frames ({result['machine']['cpu']})")
    for r in result["results"]:
        print(f"  {r['engine']:<{width}}  {r['seconds']:8.3f} s  {r['scenes_per_s']:8.1f} scenes/s  "
              f"x{r['speedup_vs_rvo2_loop']:.1f}")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
