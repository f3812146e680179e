"""Cost of the effect head's pass (and of its rollout prior alone) on the live density crowd, at the prior's
ORCA steps a frame, against forecasts alone and against the head alone on a forecast pass's encoding
with a given prior (the node's layout since 2026-12-20): 37 agents, ten pasts one frame apart after a
30 s warm-up, one torch and one numba thread (what the node's effects process runs), medians.

    .venv/bin/python docs/notebook/probes/effect_pass_cost.py [--model synthetic_effect_head]
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numba
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from prior_steps import density_histories, median_ms  # noqa: E402

from causal_predict_ros import Predictor  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="synthetic_effect_head")
    args = ap.parse_args()
    numba.set_num_threads(1)
    torch.set_num_threads(1)
    histories = density_histories()
    predictor = Predictor.load(args.model, threads=1)
    trained = predictor.model.cfg
    for steps in (10, 5, 3):
        predictor.model.cfg = replace(trained, effect_prior_steps=steps)
        settings = predictor.model.prior_settings()
        p = median_ms(lambda h, settings=settings: settings.effects(h[None]), histories)
        full = median_ms(lambda h: predictor.predict(h, effects=True), histories)
        print(f"{steps} steps a frame: prior {p:.0f} ms, forecasts and effects {full:.0f} ms")
    predictor.model.cfg = trained
    print(f"forecasts alone {median_ms(lambda h: predictor.predict(h, effects=False), histories):.0f} ms")
    # The node's layout: the head alone, on the forecast pass's encoding, with a prior given.
    staged = [(predictor.forecast_encoded(h)[1], predictor.rollout_prior(h)) for h in histories]
    head = median_ms(lambda x: predictor.head_effects(*x), staged)
    print(f"the head alone on an encoding, prior given: {head:.1f} ms")


if __name__ == "__main__":
    main()
