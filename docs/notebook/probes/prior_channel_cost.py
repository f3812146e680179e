"""Probe: the rollout prior's cost with and without its fourth channel, on the largest scene of a set.

    NUMBA_NUM_THREADS=1 .venv/bin/python docs/notebook/probes/prior_channel_cost.py data/density_test

Three channels, then four, twice over (the first call of each compiles or warms), five calls each, at
the shipped model's 5 ORCA steps a frame; prints milliseconds a call.
"""
from __future__ import annotations

import sys
import time

import numpy as np

from causal_predict_ros.sim.prior import prior_effects
from causal_predict_ros.sim.scene_set import load_scenes


def main(path: str) -> None:
    scenes = load_scenes(path)
    sizes = np.isfinite(scenes.past[:, :, -1, 0]).sum(1)
    i = int(np.argmax(sizes))
    history = scenes.past[i:i + 1].astype(np.float64)
    print(f"{sizes[i]} agents")
    for channels in (3, 4, 3, 4):
        prior_effects(history, channels, 5)
        start = time.perf_counter()
        for _ in range(5):
            prior_effects(history, channels, 5)
        print(f"{channels} channels: {(time.perf_counter() - start) / 5 * 1000:.0f} ms")


if __name__ == "__main__":
    main(sys.argv[1])
