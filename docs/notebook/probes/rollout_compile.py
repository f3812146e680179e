"""Probe: seconds of the prior's first call in a fresh process (numba compiles the rollout, or loads it
from its cache) and of a second call.

    find causal_predict_ros/sim -name 'kernel.*.nb[ic]' -delete     # for a cold cache
    .venv/bin/python docs/notebook/probes/rollout_compile.py
"""
import time

import numpy as np

from causal_predict_ros.sim.prior import prior_effects

history = np.zeros((1, 2, 8, 2))
history[0, 1] += 2.0
for call in ("first", "second"):
    t0 = time.perf_counter()
    prior_effects(history, 2, 5)
    print(f"{call} call {time.perf_counter() - t0:.1f} s")
