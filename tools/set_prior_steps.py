"""Set the ORCA steps a frame of a shipped effect head's rollout prior (ModelConfig.effect_prior_steps).

    .venv/bin/python tools/set_prior_steps.py models/synthetic_effect_head.pt 5 --note "..."

The weights stay as trained; only the config changes, and the metadata keeps what it was (``prior_steps``:
the steps it was trained with, the change, the note). The card and its metrics are the caller's to redo
(tools/effect_targets.py, ``causal-predict eval``).
"""
from __future__ import annotations

import argparse
from pathlib import Path

from causal_predict_ros.model import checkpoint
from causal_predict_ros.model.autobots import ModelConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model", type=Path)
    ap.add_argument("steps", type=int)
    ap.add_argument("--note", required=True, help="why, with the record that measured it")
    args = ap.parse_args()
    model, meta = checkpoint.load(args.model)
    if not model.cfg.effect_prior:
        raise SystemExit(f"{args.model}: its effect head reads no rollout prior")
    trained = meta.get("prior_steps", {}).get("trained", model.cfg.effect_prior_steps)
    model.cfg = ModelConfig.from_dict({**model.cfg.to_dict(), "effect_prior_steps": args.steps})
    meta["prior_steps"] = {"trained": trained, "now": args.steps, "note": args.note}
    checkpoint.save(args.model, model, meta)
    print(f"{args.model}: prior at {args.steps} ORCA steps a frame (trained at {trained})")


if __name__ == "__main__":
    main()
