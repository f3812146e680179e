"""Probe: paired differences between two models' issue-14 scorecards on the same sets.

    .venv/bin/python docs/notebook/probes/scorecard_diff.py BEFORE_RECORD[:KEY] AFTER_RECORD[:KEY] [...]

Arguments come in pairs (tools/effect_targets.py records of one pair of sets; KEY picks a model, default
the record's first); prints, for each score, the mean of after minus before over the pairs, its
least and greatest, and on how many pairs it fell.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scorecard_table import rows  # noqa: E402  (a probe beside this one: its reading of a record)

SCORES = (("AUC", "open_area", "auc"), ("Spearman", "open_area", "spearman"), ("ACE-NC", "open_area", "ace_nc"),
          ("ACE-DC / zero's", "open_area", "dc_vs_zero"), ("ACE-IC / zero's", "open_area", "ic_vs_zero"),
          ("density ACE-DC / zero's", "density", "dc_vs_zero"), ("ADE", "open_area", "ade"),
          ("density ADE", "density", "ade"))


def entry(arg: str) -> dict:
    path, _, key = arg.partition(":")
    open_area, density = rows(json.loads(Path(path).read_text()), key or None)
    return {"open_area": open_area, "density": density}


def main(argv: list[str]) -> None:
    if not argv or len(argv) % 2:
        raise SystemExit(__doc__)
    pairs = [(entry(a), entry(b)) for a, b in zip(argv[::2], argv[1::2])]
    print(f"{len(pairs)} pairs of sets")
    print("| score | mean difference | least | greatest | lower on |")
    print("|---|---|---|---|---|")
    for label, test, key in SCORES:
        d = np.array([after[test][key] - before[test][key] for before, after in pairs])
        print(f"| {label} | {d.mean():+.5f} | {d.min():+.5f} | {d.max():+.5f} | {(d < 0).sum()} |")


if __name__ == "__main__":
    main(sys.argv[1:])
