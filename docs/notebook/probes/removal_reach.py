"""How much of a crowd a present removal reaches: the share of (removed agent, other agent, frame) whose
counterfactual position differs at all from the factual one, over the 12 frames of the simulator node's
ground truth, on the live crowds after a 30 s warm-up (seed 3).

    .venv/bin/python docs/notebook/probes/removal_reach.py

A counterfactual run that recomputed only the agents a removal has reached could save at most the rest.
"""
from __future__ import annotations

import time

import numpy as np

from causal_predict_ros.constants import PRED_FRAMES
from causal_predict_ros.sim.labels import present_removal
from causal_predict_ros.sim.live import LiveCrowd

for scenario in ("density", "open_area"):
    live = LiveCrowd(scenario, 3, warmup=30.0)
    t = time.perf_counter()
    traj, _, cf, _ = present_removal(live.crowd.copy(), PRED_FRAMES, live.p)
    took = time.perf_counter() - t
    here = live.present
    n = int(here.sum())
    gap = np.abs(cf - traj[:, None]).max(-1)[0][np.ix_(here, here)]      # [j, i, frame]
    moved = (gap > 0) | np.isnan(gap)
    others = ~np.eye(n, dtype=bool)
    tiny = ((gap > 0) & (gap < 1e-6))[others].mean()
    print(f"{scenario}: {n} agents, ground truth {took * 1e3:.0f} ms; reached {moved[others].mean():.2f} "
          f"(under 1e-6 m: {tiny:.2f}); by frame {moved[others].mean(0).round(2).tolist()}")
