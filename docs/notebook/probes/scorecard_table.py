"""Probe: one row per (set, model) from tools/effect_targets.py records, and whether each meets issue 14's targets.

    .venv/bin/python docs/notebook/probes/scorecard_table.py NAME=RECORD.json[:MODEL_KEY] ...

After the rows, for three rows or more: each target's mean and standard deviation over them, its margin
(the mean's distance from the limit, in deviations) and the rows that miss it.

Each argument names a row: a record of tools/effect_targets.py (its first model, or MODEL_KEY) or of
prior_lag.py (its fresh-prior row). Targets: AUC >= 0.95, Spearman >= 0.7, ACE-NC <= 0.03 m, ACE-DC <= 0.5x
and ACE-IC <= 0.6x the zero estimator's, density ACE-DC <= 0.6x.
"""
from __future__ import annotations

import json
import sys

import numpy as np

# Issue 14's targets, the one list the probes check: (label, test set, record key, limit, a lower bound).
TARGETS = (("AUC", "open_area", "auc", 0.95, True), ("Spearman", "open_area", "spearman", 0.7, True),
           ("ACE-NC", "open_area", "ace_nc", 0.03, False), ("ACE-DC", "open_area", "dc_vs_zero", 0.5, False),
           ("ACE-IC", "open_area", "ic_vs_zero", 0.6, False),
           ("density ACE-DC", "density", "dc_vs_zero", 0.6, False))


def rows(record: dict, key: str | None) -> tuple[dict, dict]:
    if "rows" in record:                                             # prior_lag.py: the fresh prior's row
        fresh = record["rows"][0]
        return fresh["open_area"], fresh["density"]
    entry = record["models"][key] if key else next(iter(record["models"].values()))
    return entry["open_area"], entry["density"]


def scores(o: dict, d: dict) -> list[float]:
    """The open-area (``o``) and density (``d``) results in TARGETS' order."""
    sets = {"open_area": o, "density": d}
    return [sets[s][k] for _, s, k, _, _ in TARGETS]


def meets_all(x: np.ndarray) -> np.ndarray:
    """Whether scores (..., len(TARGETS)) meet every target."""
    limits, lower = np.array([t[3] for t in TARGETS]), np.array([t[4] for t in TARGETS])
    return np.where(lower, x >= limits, x <= limits).all(-1)


def meets(o: dict, d: dict) -> bool:
    return bool(meets_all(np.array(scores(o, d))))


def spread(names: list[str], table: np.ndarray) -> None:
    """Per target: mean, standard deviation, margin in deviations, and the rows that miss it."""
    print("\n| target | limit | mean | standard deviation | margin in deviations | rows that miss it |")
    print("|---|---|---|---|---|---|")
    for (label, _, _, limit, lower), x in zip(TARGETS, table.T):
        mean, sd = x.mean(), x.std(ddof=1)
        missed = [n for n, v in zip(names, x) if (v < limit if lower else v > limit)]
        print(f"| {label} | {'>=' if lower else '<='} {limit} | {mean:.4f} | {sd:.4f} | "
              f"{abs(mean - limit) / sd:.1f} | {len(missed)} ({', '.join(missed) or '-'}) |")


def main(argv: list[str]) -> None:
    print("| row | ADE | AUC | Spearman | ACE-NC | ACE-DC / zero's | ACE-IC / zero's | density ADE | "
          "density ACE-DC / zero's | all targets |")
    print("|---|" + "---|" * 9)
    names, table = [], []
    for arg in argv:
        name, _, spec = arg.partition("=")
        path, _, key = spec.partition(":")
        o, d = rows(json.load(open(path)), key or None)
        print(f"| {name} | {o['ade']:.4f} | {o['auc']:.4f} | {o['spearman']:.3f} | {o['ace_nc']:.4f} | "
              f"{o['dc_vs_zero']:.4f}x | {o['ic_vs_zero']:.4f}x | {d['ade']:.4f} | {d['dc_vs_zero']:.4f}x | "
              f"{'yes' if meets(o, d) else 'no'} |")
        names.append(name)
        table.append(scores(o, d))
    if len(table) >= 3:
        passed = int(meets_all(np.array(table)).sum())
        print(f"\nevery target on {passed} of {len(table)}")
        spread(names, np.array(table))


if __name__ == "__main__":
    main(sys.argv[1:])
