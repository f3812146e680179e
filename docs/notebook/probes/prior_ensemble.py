"""Probe: the rollout prior's guesses by themselves, and means over them, on the ego's rows of a present set.

    NUMBA_NUM_THREADS=2 .venv/bin/python docs/notebook/probes/prior_ensemble.py OPEN [--steps 5]

Guess 0 heads for a goal along the observed displacement, guess 1 along the last velocity, guess 2 is the
mean of two rollouts with guess 0's goal turned sim/prior.TURN_DEG either way (sim/prior.py). Each row
scores one estimate (a guess, or a mean weighted by the rollouts behind it) as prior_memory.py's ``alone``
does; the last line is the rows as JSON.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from causal_predict_ros.constants import DIRECT_CAUSAL, EGO, INDIRECT_CAUSAL, NON_CAUSAL
from causal_predict_ros.evaluation.metrics import separation
from causal_predict_ros.sim.prior import prior_effects
from causal_predict_ros.sim.scene_set import load_scenes


def scores(est: np.ndarray, scenes) -> dict:
    true, cat = scenes.effects[:, EGO].astype(float), scenes.category[:, EGO]
    m = np.isfinite(true) & scenes.present
    m[:, EGO] = False
    t, e, c = true[m], est[:, EGO][m], cat[m]
    err = np.abs(e - t)
    auc, spearman = separation(t, e)
    return {"auc": auc, "spearman": spearman, "ace_nc": float(err[c == NON_CAUSAL].mean()),
            "dc_over_zero": float(err[c == DIRECT_CAUSAL].mean() / t[c == DIRECT_CAUSAL].mean()),
            "ic_over_zero": float(err[c == INDIRECT_CAUSAL].mean() / t[c == INDIRECT_CAUSAL].mean()),
            "ic_pairs": int((c == INDIRECT_CAUSAL).sum())}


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
    out = {}
    for name, est in rows.items():
        out[name] = s = scores(est, scenes)
        print(f"{name:42s} AUC {s['auc']:.3f} Spearman {s['spearman']:.3f} ACE-NC {s['ace_nc']:.4f} "
              f"DC/zero {s['dc_over_zero']:.3f} IC/zero {s['ic_over_zero']:.3f} ({s['ic_pairs']} IC pairs)")
    print(json.dumps({"data": str(Path(args.open_area)), "steps": args.steps, "rows": out}))


if __name__ == "__main__":
    main(sys.argv[1:])
