"""Probe: does averaging the rollout prior over more goal turns keep improving it? The prior's guesses and
means over them, with guess 2's turn (sim/prior.TURN_DEG, 10 degrees) set to other angles.

    NUMBA_NUM_THREADS=2 .venv/bin/python docs/notebook/probes/prior_turns.py OPEN [--steps 5] [--turns 5 20 30]

Each angle's call gives guess 2 as the mean of two rollouts turned that far either way; a mean over angles
weights each rollout once. Rows scored as prior_ensemble.py scores them (prior_memory.score_alone); the last
line is the rows as JSON.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from causal_predict_ros.sim import prior
from causal_predict_ros.sim.scene_set import load_scenes

sys.path.insert(0, str(Path(__file__).resolve().parent))
from prior_memory import score_alone  # noqa: E402  (a probe beside this one)


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("open_area")
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--turns", type=float, nargs="+", default=[5.0, 20.0, 30.0])
    args = ap.parse_args(argv)
    scenes = load_scenes(args.open_area)
    past = scenes.past.astype(np.float64)
    g = prior.prior_effects(past, 3, args.steps)
    turned = {prior.TURN_DEG: g[..., 2]}
    for deg in args.turns:
        prior.TURN_DEG = deg
        turned[deg] = prior.prior_effects(past, 3, args.steps)[..., 2]
    base = g[..., 0] + g[..., 1]                                    # two rollouts
    rows = {"the shipped four rollouts (turns 10)": (base + 2 * turned[10.0]) / 4}
    for deg in args.turns:
        rows[f"turns {deg:g} alone (2 rollouts)"] = turned[deg]
        rows[f"four rollouts, turns {deg:g}"] = (base + 2 * turned[deg]) / 4
        rows[f"six rollouts, turns 10 and {deg:g}"] = (base + 2 * turned[10.0] + 2 * turned[deg]) / 6
    rows["all rollouts"] = (base + 2 * sum(turned.values())) / (2 + 2 * len(turned))
    out = {name: score_alone(name, est, scenes, width=42) for name, est in rows.items()}
    print(json.dumps({"data": str(Path(args.open_area)), "steps": args.steps, "rows": out}))


if __name__ == "__main__":
    main(sys.argv[1:])
