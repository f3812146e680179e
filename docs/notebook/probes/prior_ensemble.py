"""Probe: the rollout prior's guesses by themselves, and means over them, on the ego's rows of a present set.

    NUMBA_NUM_THREADS=2 .venv/bin/python docs/notebook/probes/prior_ensemble.py OPEN [--steps 5]

Guess 0 heads for a goal along the observed displacement, guess 1 along the last velocity, guess 2 is the
mean of two rollouts with guess 0's goal turned sim/prior.TURN_DEG either way (sim/prior.py). Each row
scores one estimate (a guess, or a mean weighted by the rollouts behind it) as prior_memory.py's ``alone``
does (its score_alone); the last line is the rows as JSON.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from causal_predict_ros.sim.prior import prior_effects
from causal_predict_ros.sim.scene_set import load_scenes

sys.path.insert(0, str(Path(__file__).resolve().parent))
from prior_memory import score_alone  # noqa: E402  (a probe beside this one)


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("open_area")
    ap.add_argument("--steps", type=int, default=5)
    args = ap.parse_args(argv)
    scenes = load_scenes(args.open_area)
    g = prior_effects(scenes.past.astype(np.float64), 3, args.steps)
    rows = {"guess 0 (displacement)": g[..., 0], "guess 1 (last velocity)": g[..., 1],
            "guess 2 (displacement turned either way)": g[..., 2],
            "mean of guesses 0 and 1": g[..., :2].mean(-1),
            "mean of guess 0 and guess 2's rollouts": (g[..., 0] + 2 * g[..., 2]) / 3,
            "mean of all four rollouts": (g[..., 0] + g[..., 1] + 2 * g[..., 2]) / 4}
    out = {name: score_alone(name, est, scenes, width=42) for name, est in rows.items()}
    print(json.dumps({"data": str(Path(args.open_area)), "steps": args.steps, "rows": out}))


if __name__ == "__main__":
    main(sys.argv[1:])
