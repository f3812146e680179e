"""The shipped effect head reading a stale rollout prior: the prior rolled out from the observed tracks
``lag`` frames (0.4 s each) before the present, the head itself on the present tracks.

    .venv/bin/python docs/notebook/probes/prior_lag.py OPEN_AREA_TEST DENSITY_TEST [--lags 0 1 2] \
        [--model synthetic_effect_head] [--refresh-direct] [--out F.json]

What a node gets when the prior is computed beside the forecasts, at the rate the CPU allows, and the
head (cheap) runs on every frame with the newest prior there is. An agent not yet observed ``lag``
frames ago has no stale prior: its pairs read a prior of 0 here (the node leaves them out instead);
``no_prior_pairs`` counts the ego's scored pairs that involve such an agent. ``--refresh-direct``: the
who-looks-direct channel of every pair also reads the present tracks (the node's ``StalePrior.filled``
does so for the pairs of agents the prior does not know).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "tools"))

from effect_targets import score  # noqa: E402

from causal_predict_ros.constants import PRIOR_CHANNELS  # noqa: E402
from causal_predict_ros.model import predictor as predictor_module  # noqa: E402
from causal_predict_ros.model.predictor import Predictor  # noqa: E402
from causal_predict_ros.sim import prior  # noqa: E402
from causal_predict_ros.sim.scene_set import load_scenes  # noqa: E402


def stale_prior(lag: int, counter: list[int], refresh_direct: bool = False):
    def compute(h, guesses, steps, **rule):          # rule: the model's heading rule and its weights
        if lag == 0:
            return prior.prior_effects(h, guesses, steps, **rule)
        out = prior.prior_effects(h[:, :, :-lag], guesses, steps, **rule)
        if refresh_direct and guesses == PRIOR_CHANNELS:
            np.maximum(out[..., -1], prior.looks_direct(h), out=out[..., -1])
        seen_then = np.isfinite(h[:, :, -1 - lag]).all(-1)
        seen_now = np.isfinite(h[:, :, -1]).all(-1)
        late = seen_now & ~seen_then                                  # no stale prior for these
        counter[0] += int((late[:, 1:] & seen_now[:, :1]).sum())      # the ego's pairs with one
        return out
    return compute


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("open_area", type=Path)
    ap.add_argument("density", type=Path)
    ap.add_argument("--lags", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--model", default="synthetic_effect_head")
    ap.add_argument("--refresh-direct", action="store_true")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    predictor = Predictor.load(args.model, threads=2)
    rows = []
    for lag in args.lags:
        row: dict = {"lag_frames": lag, "lag_s": 0.4 * lag}
        for name, data in (("open_area", args.open_area), ("density", args.density)):
            counter = [0]
            predictor_module.prior_effects = stale_prior(lag, counter, args.refresh_direct)
            m = score(predictor, data)
            row[name] = {k: m[k] for k in ("ade", "ace_nc", "ace_dc", "ace_ic", "auc", "spearman",
                                           "dc_vs_zero", "ic_vs_zero", "pairs")}
            row[name]["no_prior_pairs"] = counter[0]
            row[name]["scenes"] = len(load_scenes(data))
        rows.append(row)
        o, d = row["open_area"], row["density"]
        print(f"lag {lag}: open area AUC {o['auc']:.3f} Spearman {o['spearman']:.3f} NC {o['ace_nc']:.4f} "
              f"DC {o['dc_vs_zero']:.3f}x IC {o['ic_vs_zero']:.3f}x (no prior {o['no_prior_pairs']}/{o['pairs']}) "
              f"| density AUC {d['auc']:.3f} NC {d['ace_nc']:.4f} DC {d['dc_vs_zero']:.3f}x "
              f"(no prior {d['no_prior_pairs']}/{d['pairs']})", flush=True)
    if args.out:
        args.out.write_text(json.dumps({"model": args.model, "refresh_direct": args.refresh_direct,
                                        "open_area": str(args.open_area),
                                        "density": str(args.density), "rows": rows}, indent=1, default=float) + "\n")


if __name__ == "__main__":
    main()
