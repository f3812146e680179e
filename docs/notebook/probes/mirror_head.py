"""Probe: the effect head averaged over a scene and its mirror image (y -> -y), offline, against the head
alone. The simulator's rules are mirror-symmetric, so the truth is too; the learned head is not.

    .venv/bin/python docs/notebook/probes/mirror_head.py OPEN DENSITY [--model M] [--out F.json]
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tools"))
from effect_targets import COLUMNS, score  # noqa: E402

from causal_predict_ros.files import write_json  # noqa: E402
from causal_predict_ros.model.predictor import Predictor  # noqa: E402

MIRROR = np.array([1.0, -1.0])


class Mirrored(Predictor):
    def effect_rows(self, histories, agent):
        return 0.5 * (super().effect_rows(histories, agent) + super().effect_rows(histories * MIRROR, agent))


ap = argparse.ArgumentParser()
ap.add_argument("open", type=Path)
ap.add_argument("density", type=Path)
ap.add_argument("--model", default="synthetic_effect_head")
ap.add_argument("--out", type=Path)
args = ap.parse_args()
base = Predictor.load(args.model, threads=2)
out = {}
for name, predictor in (("head", base), ("head, mirror-averaged", Mirrored(base.model, base.metadata, "head"))):
    out[name] = {"open_area": score(predictor, args.open), "density": score(predictor, args.density)}
    o = out[name]["open_area"]
    print(f"| {name} | " + " | ".join(f"{o[k]:.3f}" for k in COLUMNS) +
          f" | {out[name]['density']['dc_vs_zero']:.3f} | {out[name]['density']['auc']:.3f} |", flush=True)
if args.out:
    write_json(args.out, json.loads(json.dumps(out, default=float)))
