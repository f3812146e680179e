"""A trained model with only its first K decoder layers, as a starting point for fine-tuning a lighter
forecaster (the encoder, the learned queries and the output head keep their trained weights).

    .venv/bin/python tools/drop_decoder_layers.py runs/baseline/best.pt --keep 1 --out runs/baseline_dec1_init.pt

Then train with ``init:`` the written file and ``decoder_layers: K`` under ``model:`` (the configs must
match; configs/baseline_dec1.yaml does this).
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from causal_predict_ros.errors import ModelLoadError
from causal_predict_ros.model import checkpoint
from causal_predict_ros.model.autobots import Forecaster


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model", type=Path)
    ap.add_argument("--keep", type=int, required=True, help="decoder layers to keep, from the first")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    try:
        model, metadata = checkpoint.load(args.model)
    except ModelLoadError as e:
        print(f"drop_decoder_layers: {e}", file=sys.stderr)
        return 2
    if not 1 <= args.keep < model.cfg.decoder_layers:
        print(f"drop_decoder_layers: --keep must be 1 to {model.cfg.decoder_layers - 1} "
              f"(the model has {model.cfg.decoder_layers} decoder layers)", file=sys.stderr)
        return 2
    lighter = Forecaster(dataclasses.replace(model.cfg, decoder_layers=args.keep))
    dropped = {f"decoder.{i}." for i in range(args.keep, model.cfg.decoder_layers)}
    state = {k: v for k, v in model.state_dict().items() if not any(k.startswith(p) for p in dropped)}
    lighter.load_state_dict(state)          # strict: every kept weight has its place
    checkpoint.save(args.out, lighter, {**metadata, "derived_from": str(args.model),
                                        "decoder_layers_kept": args.keep})
    print(f"{args.out}: {sum(p.numel() for p in lighter.parameters())} parameters "
          f"(from {sum(p.numel() for p in model.parameters())})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
