"""Two ETH-UCY methods paired by seed: each seed's test ADE per fold and over the five, and the second
method minus the first in mm, from the records of `causal-predict ethucy experiments`
(DIR/<fold>/<method>_<pct>_s<seed>.json, as kept under docs/results/).

    .venv/bin/python docs/notebook/probes/ethucy_paired.py docs/results/ethucy_long baseline ranking --pct 100
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

FOLDS = ("eth", "hotel", "univ", "zara1", "zara2")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("records", type=Path)
    ap.add_argument("first")
    ap.add_argument("second")
    ap.add_argument("--pct", type=int, default=100)
    args = ap.parse_args()
    seeds = sorted({int(p.stem.rsplit("_s", 1)[1]) for p in args.records.glob(f"*/{args.first}_{args.pct}_s*.json")})
    print(f"| seed | method | {' | '.join(FOLDS)} | average ADE / FDE |")
    print("|---" * (len(FOLDS) + 3) + "|")
    for seed in seeds:
        ade = {}
        for method in (args.first, args.second):
            runs = [json.loads((args.records / f / f"{method}_{args.pct}_s{seed}.json").read_text()) for f in FOLDS]
            ade[method] = [r["test_ade"] for r in runs]
            fde = sum(r["test_fde"] for r in runs) / len(runs)
            print(f"| {seed} | {method} | " + " | ".join(f"{a:.4f}" for a in ade[method])
                  + f" | {sum(ade[method]) / len(runs):.4f} / {fde:.4f} |")
        diff = [1000 * (b - a) for a, b in zip(ade[args.first], ade[args.second])]
        print(f"| {seed} | {args.second} minus {args.first} (mm) | " + " | ".join(f"{d:+.1f}" for d in diff)
              + f" | {sum(diff) / len(diff):+.1f} |")


if __name__ == "__main__":
    main()
