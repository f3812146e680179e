"""Redraw a Fig. 5 comparison (ACE by quantile of the true effect) from evaluation records alone.

    .venv/bin/python tools/plot_fig5.py --out docs/results/ace_by_quantile.png \
        control=baseline_ft augment=augment contrastive=contrastive ranking=ranking [--seeds 0 1 2]

Each LABEL=PREFIX names the records docs/results/PREFIX_s{seed}__open_area.json that tools/results.py
wrote (a PREFIX without seeds, e.g. baseline, is read as docs/results/PREFIX__open_area.json); the
first is the reference the lower panel subtracts (evaluation/plots.py, ``ace_by_quantile``).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from causal_predict_ros.evaluation.plots import ace_by_quantile

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def records(prefix: str, seeds: list[int], test: str) -> list[dict]:
    seeded = [RESULTS / f"{prefix}_s{s}__{test}.json" for s in seeds]
    found = [p for p in seeded if p.exists()] or [p for p in [RESULTS / f"{prefix}__{test}.json"] if p.exists()]
    if not found:
        raise SystemExit(f"no records for {prefix} ({seeded[0].name} or {prefix}__{test}.json)")
    return [json.loads(p.read_text())["ace_by_quantile"] for p in found]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("groups", nargs="+", metavar="LABEL=PREFIX")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--test", default="open_area")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--title", default="ACE by quantile of the true effect (ID test, start labels)")
    args = ap.parse_args()
    groups = dict(g.split("=", 1) for g in args.groups)
    ace_by_quantile({label: records(prefix, args.seeds, args.test) for label, prefix in groups.items()},
                    args.out, args.title)
    print(args.out)


if __name__ == "__main__":
    main()
