"""Average the weights of models of one network into one model file (checkpoint.average).

    .venv/bin/python tools/average_weights.py A.pt B.pt [C.pt ...] --out SOUP.pt

Used for fine-tunes of one start that differ only in their batch order (the shipped effect head:
docs/notebook/2026-12-21-head-seeds.md, 2026-12-21-direct-flag.md).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from causal_predict_ros.errors import ModelLoadError
from causal_predict_ros.model import checkpoint


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+", type=Path)
    ap.add_argument("--out", required=True, type=Path)
    args = ap.parse_args()
    try:
        model, meta = checkpoint.average(args.models)
    except ModelLoadError as e:
        sys.exit(f"average_weights: {e}")
    checkpoint.save(args.out, model, meta)
    print(f"{args.out}: the mean of {len(args.models)} models")


if __name__ == "__main__":
    main()
