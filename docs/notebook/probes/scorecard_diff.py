"""Probe: paired differences between two models' issue-14 scorecards on the same sets.

    .venv/bin/python docs/notebook/probes/scorecard_diff.py BEFORE_RECORD[:KEY] AFTER_RECORD[:KEY] [...]

Arguments come in pairs (tools/effect_targets.py records of one pair of sets; KEY picks a model, default
the record's first); prints, for each score, the mean of after minus before over the pairs, its
least and greatest, and on how many pairs it fell.
"""
from __future__ import annotations

import json
import sys

import numpy as np

SCORES = (("AUC", "open_area", "auc"), ("Spearman", "open_area", "spearman"), ("ACE-NC", "open_area", "ace_nc"),
          ("ACE-DC / zero's", "open_area", "dc_vs_zero"), ("ACE-IC / zero's", "open_area", "ic_vs_zero"),
          ("density ACE-DC / zero's", "density", "dc_vs_zero"), ("ADE", "open_area", "ade"),
          ("density ADE", "density", "ade"))


def entry(arg: str) -> dict:
    path, _, key = arg.partition(":")
    models = json.load(open(path))["models"]
    return models[key] if key else next(iter(models.values()))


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
