"""Give a model's rollout prior the learned heading rule: train its heading net (train/heading.py) and
write the model with it (ModelConfig.effect_prior_heading ``learned``, Forecaster.heading_net).

    .venv/bin/python tools/fit_heading_net.py models/synthetic_effect_head.pt --train data/p14_train20k \
        data/p14_dens_train2k --val data/p14_val --out runs/heading/QR_learned.pt [--epochs 30] [--seed 0]

The other weights stay as they were; the metadata gains ``heading_net`` (the datasets, the validation
angles of the displacement rule and of the net). The effect head was trained on another rule's prior:
train it on this one before shipping (docs/notebook/2026-12-21-goal-headings.md).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from causal_predict_ros.model import checkpoint
from causal_predict_ros.model.heading_net import with_heading_net
from causal_predict_ros.train.heading import fit


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model", type=Path)
    ap.add_argument("--train", type=Path, nargs="+", required=True, help="simulated datasets (their goals)")
    ap.add_argument("--val", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    model, meta = checkpoint.load(args.model)
    if not model.cfg.effect_prior:
        raise SystemExit(f"{args.model}: its effect head reads no rollout prior")
    net, report = fit(args.train, args.val, epochs=args.epochs, seed=args.seed)
    meta = {**meta, "heading_net": {"from": str(args.model), "train": [str(p) for p in args.train],
                                    "val": str(args.val), "epochs": args.epochs, "seed": args.seed, **report}}
    checkpoint.save(args.out, with_heading_net(model, net), meta)
    print(json.dumps({"out": str(args.out), "displacement": report["displacement"], "learned": report["learned"],
                      "best_epoch": report["best_epoch"]}))


if __name__ == "__main__":
    main()
