"""Probe: one row per (set, model) from tools/effect_targets.py records, and whether each meets issue 14's targets.

    .venv/bin/python docs/notebook/probes/scorecard_table.py NAME=RECORD.json[:MODEL_KEY] ...

Each argument names a row: a record of tools/effect_targets.py (its first model, or MODEL_KEY) or of
prior_lag.py (its fresh-prior row). Targets: AUC >= 0.95, Spearman >= 0.7, ACE-NC <= 0.03 m, ACE-DC <= 0.5x
and ACE-IC <= 0.6x the zero estimator's, density ACE-DC <= 0.6x.
"""
from __future__ import annotations

import json
import sys


def rows(record: dict, key: str | None) -> tuple[dict, dict]:
    if "rows" in record:                                             # prior_lag.py: the fresh prior's row
        fresh = record["rows"][0]
        return fresh["open_area"], fresh["density"]
    entry = record["models"][key] if key else next(iter(record["models"].values()))
    return entry["open_area"], entry["density"]


def meets(o: dict, d: dict) -> bool:
    return (o["auc"] >= 0.95 and o["spearman"] >= 0.7 and o["ace_nc"] <= 0.03 and o["dc_vs_zero"] <= 0.5
            and o["ic_vs_zero"] <= 0.6 and d["dc_vs_zero"] <= 0.6)


def main(argv: list[str]) -> None:
    print("| row | ADE | AUC | Spearman | ACE-NC | ACE-DC / zero's | ACE-IC / zero's | density ADE | "
          "density ACE-DC / zero's | all targets |")
    print("|---|" + "---|" * 9)
    for arg in argv:
        name, _, spec = arg.partition("=")
        path, _, key = spec.partition(":")
        o, d = rows(json.load(open(path)), key or None)
        print(f"| {name} | {o['ade']:.4f} | {o['auc']:.4f} | {o['spearman']:.3f} | {o['ace_nc']:.4f} | "
              f"{o['dc_vs_zero']:.4f}x | {o['ic_vs_zero']:.4f}x | {d['ade']:.4f} | {d['dc_vs_zero']:.4f}x | "
              f"{'yes' if meets(o, d) else 'no'} |")


if __name__ == "__main__":
    main(sys.argv[1:])
