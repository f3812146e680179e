"""Probe: two models' effect errors by category over every agent's row of a present set (not only the
ego's), with the head's prior fresh or LAG frames old, as the predictor node scores its live crowd.

    NUMBA_NUM_THREADS=1 .venv/bin/python docs/notebook/probes/all_rows.py SET MODEL_A MODEL_B [--lag 1]
"""
from __future__ import annotations

import argparse

import numpy as np

from causal_predict_ros import Predictor
from causal_predict_ros.constants import DIRECT_CAUSAL, INDIRECT_CAUSAL, NON_CAUSAL
from causal_predict_ros.sim.scene_set import load_scenes

CATEGORIES = (("NC", NON_CAUSAL), ("DC", DIRECT_CAUSAL), ("IC", INDIRECT_CAUSAL))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("data")
    ap.add_argument("models", nargs=2)
    ap.add_argument("--lag", type=int, default=0, help="the prior from the tracks this many frames ago")
    args = ap.parse_args()
    scenes = load_scenes(args.data)
    for name in args.models:
        p = Predictor.load(name, threads=1)
        rows: dict = {c: [] for _, c in CATEGORIES}
        ego: dict = {c: [] for _, c in CATEGORIES}
        for s in range(len(scenes)):
            n = int(scenes.present[s].sum())
            h = scenes.past[s, :n].astype(np.float64)
            prior = None
            if args.lag:                          # the tracks then: the window's last frames cut
                prior = p.model.prior_settings().effects(h[None, :, :-args.lag])[0]
            est = p.predict(h, prior=prior).effects
            true, cat = scenes.effects[s, :n, :n], scenes.category[s, :n, :n]
            for _, c in CATEGORIES:
                m = (cat == c) & np.isfinite(true) & np.isfinite(est)
                rows[c].extend(np.abs(est - true)[m])
                ego[c].extend(np.abs(est - true)[0][m[0]])
        print(f"{name} lag {args.lag}: every row " + " ".join(f"{k} {np.mean(rows[c]):.4f}" for k, c in CATEGORIES)
              + " | the ego's row " + " ".join(f"{k} {np.mean(ego[c]):.4f}" for k, c in CATEGORIES), flush=True)


if __name__ == "__main__":
    main()
