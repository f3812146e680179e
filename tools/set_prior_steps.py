"""Set the ORCA steps a frame of a shipped effect head's rollout prior (ModelConfig.effect_prior_steps).

    .venv/bin/python tools/set_prior_steps.py models/synthetic_effect_head.pt 5 --note "..." \
        [--targets docs/results/effect_targets_prior5.json] [--eval open_area_present=F.json ...]

The weights stay as trained; only the config changes, and the metadata keeps what it was (``prior_steps``:
the steps it was trained with, the change, the note, and the notes of earlier calls). Called with the
steps unchanged it records a change of the prior's code (the note says which) with the scores measured
after it. ``--targets`` (tools/effect_targets.py's record, this
model's entries) and ``--eval TEST=F`` (``causal-predict eval --json``) replace the metadata's effect
scorecard and test metrics with the ones measured at the new resolution; the card (models/NAME.md) is the
caller's to update.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from causal_predict_ros.model import checkpoint
from causal_predict_ros.model.autobots import ModelConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model", type=Path)
    ap.add_argument("steps", type=int)
    ap.add_argument("--note", required=True, help="why, with the record that measured it")
    ap.add_argument("--targets", type=Path, help="tools/effect_targets.py record with this model's entries")
    ap.add_argument("--eval", action="append", default=[], metavar="TEST=FILE",
                    help="causal-predict eval --json record of a test set the metadata lists")
    args = ap.parse_args()
    model, meta = checkpoint.load(args.model)
    if not model.cfg.effect_prior:
        raise SystemExit(f"{args.model}: its effect head reads no rollout prior")
    before = meta.get("prior_steps", {})
    trained = before.get("trained", model.cfg.effect_prior_steps)
    model.cfg = ModelConfig.from_dict({**model.cfg.to_dict(), "effect_prior_steps": args.steps})
    earlier = before.get("earlier_notes", []) + ([before["note"]] if "note" in before else [])
    meta["prior_steps"] = {"trained": trained, "now": args.steps, "note": args.note, "earlier_notes": earlier}
    if args.targets:
        entries = json.loads(args.targets.read_text())["models"]
        mine = {e["estimator"]: e for spec, e in entries.items() if Path(spec.split(":")[0]).stem == args.model.stem}
        if not mine:
            raise SystemExit(f"{args.targets}: no entry for {args.model.stem}")
        meta["effect_targets"] = mine
    for item in args.eval:
        test, _, path = item.partition("=")
        measured = json.loads(Path(path).read_text())
        listed = meta.setdefault("test_metrics", {}).get(test)
        if listed is None:
            raise SystemExit(f"{args.model}: its metadata lists no test set {test!r}")
        meta["test_metrics"][test] = {k: measured.get(k) for k in listed}
    checkpoint.save(args.model, model, meta)
    print(f"{args.model}: prior at {args.steps} ORCA steps a frame (trained at {trained})")


if __name__ == "__main__":
    main()
