"""Issue 14's scorecard: how well models' effect estimates track present-removal truth, against zero.

    .venv/bin/python tools/effect_targets.py --models synthetic_ranking_present models/new.pt[:removal] \
        --open-area data/test_present_s77 --density data/density_present_s78 --out docs/results/effect_targets.json

For each model (``path:estimator`` picks an estimator, default the model's own) on each test set: ADE,
FDE, ACE by category, AUC and Spearman (``causal-predict eval``'s metrics, every scene), and the
ratios of ACE-DC and ACE-IC to the zero estimator's on the same pairs (predicting "nobody affects
anybody": its error is the true effect itself). Prints a markdown table; ``--out`` keeps the JSON.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from causal_predict_ros.constants import DIRECT_CAUSAL, INDIRECT_CAUSAL
from causal_predict_ros.evaluation.metrics import evaluate
from causal_predict_ros.files import write_json
from causal_predict_ros.model.predictor import Predictor
from causal_predict_ros.sim.scene_set import load_scenes

COLUMNS = ("ade", "fde", "ace_nc", "ace_dc", "ace_ic", "auc", "spearman", "dc_vs_zero", "ic_vs_zero")


def score(predictor: Predictor, data: Path) -> dict:
    metrics = evaluate(predictor, load_scenes(data))
    pairs = metrics.pop("_pairs")
    # The zero estimator's error on a pair is its true effect.
    metrics["zero"] = {key: float(np.mean(pairs["true"][pairs["category"] == code]))
                       for key, code in (("ace_dc", DIRECT_CAUSAL), ("ace_ic", INDIRECT_CAUSAL))}
    metrics["pairs"] = int(len(pairs["true"]))
    return metrics


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="+", required=True, help="model[:estimator] ...")
    ap.add_argument("--open-area", type=Path, required=True, help="present-removal open-area test set")
    ap.add_argument("--density", type=Path, help="present-removal density test set")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    result = {"open_area": str(args.open_area), "density": str(args.density) if args.density else None,
              "models": {}}
    print("| model | estimator | ADE | FDE | ACE-NC | ACE-DC | ACE-IC | AUC | Spearman | ACE-DC / zero's | "
          "ACE-IC / zero's | density ACE-DC / zero's |")
    print("|---|" + "---|" * 11)
    for spec in args.models:
        name, _, estimator = spec.partition(":")
        predictor = Predictor.load(name, threads=args.threads, estimator=estimator or "model")
        entry = {"estimator": predictor.estimator, "open_area": score(predictor, args.open_area)}
        if args.density:
            entry["density"] = score(predictor, args.density)
        result["models"][spec] = entry
        o = entry["open_area"]
        dens = f"{entry['density']['dc_vs_zero']:.2f}x" if args.density else "-"
        print(f"| {name} | {predictor.estimator} | " + " | ".join(
            f"{o[k]:.3f}" if not k.endswith("zero") else f"{o[k]:.2f}x" for k in COLUMNS) + f" | {dens} |",
            flush=True)
    if args.out:
        write_json(args.out, json.loads(json.dumps(result, default=float)))


if __name__ == "__main__":
    main()
