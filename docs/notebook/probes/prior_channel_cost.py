"""Probe: the rollout prior's cost with and without its fourth channel, on the largest scene of a set.

    NUMBA_NUM_THREADS=1 .venv/bin/python docs/notebook/probes/prior_channel_cost.py data/density_test [--out F.json]

Three channels, then four, in turns, ROUNDS times (each round's first call warms), five calls each, at
the shipped model's 5 ORCA steps a frame; prints milliseconds a call, and the median of each.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from causal_predict_ros.sim.prior import prior_effects
from causal_predict_ros.sim.scene_set import load_scenes

ROUNDS = 4


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("data")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    scenes = load_scenes(args.data)
    sizes = np.isfinite(scenes.past[:, :, -1, 0]).sum(1)
    i = int(np.argmax(sizes))
    history = scenes.past[i:i + 1].astype(np.float64)
    print(f"{sizes[i]} agents")
    ms: dict[int, list[float]] = {3: [], 4: []}
    for channels in (3, 4) * ROUNDS:
        prior_effects(history, channels, 5)
        start = time.perf_counter()
        for _ in range(5):
            prior_effects(history, channels, 5)
        ms[channels].append((time.perf_counter() - start) / 5 * 1000)
        print(f"{channels} channels: {ms[channels][-1]:.0f} ms")
    result = {"data": args.data, "agents": int(sizes[i]), "ms_per_call": ms,
              "median_ms": {c: float(np.median(v)) for c, v in ms.items()}}
    print(result["median_ms"])
    if args.out:
        args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
