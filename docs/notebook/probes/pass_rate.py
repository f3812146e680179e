"""Probe: how often a fresh pair of test sets would meet every target of issue 14, per model.

    .venv/bin/python docs/notebook/probes/pass_rate.py NAME=DIR:TAG[:KEY][,DIR:TAG[:KEY]...] ... \
        [--seeds S ...] [--draws 200000]

Each argument names the records of tools/effect_targets.py for one model on the pairs of sets (the ten
development pairs unless --seeds names others), DIR/s{seed}_{seed+1}_{TAG}.json, the record's first
model or KEY (a folder's path holds no colon); a seed's record is read from the first folder that has
it. The count is how many of the pairs meet every target. The rate models a fresh pair as the model's
mean over the pairs plus the set-to-set spread: a normal draw with the covariance of the first model's
six scores around their mean (the same draws for every model, so the rates compare), and counts the
draws that meet every target.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scorecard_table import TARGETS, meets_all, rows, scores

SEEDS = (77, 91, 93, 101, 111, 121, 131, 141, 151, 161)
NAMES = [t[0] for t in TARGETS]


def sets(sources: list[tuple[Path, str, str | None]], seeds) -> np.ndarray:
    """Scores (seed, target) from the first of ``sources`` (folder, tag, model key) with each seed's record."""
    out = []
    for s in seeds:
        found = [src for src in sources if (src[0] / f"s{s}_{s + 1}_{src[1]}.json").is_file()]
        if not found:
            raise SystemExit(f"no record s{s}_{s + 1}_TAG.json for seed {s} in "
                             + ", ".join(str(folder) for folder, _, _ in sources))
        folder, tag, key = found[0]
        out.append(scores(*rows(json.loads((folder / f"s{s}_{s + 1}_{tag}.json").read_text()), key)))
    return np.array(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+", help="NAME=DIR:TAG[:KEY][,DIR:TAG[:KEY]...]")
    ap.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    ap.add_argument("--draws", type=int, default=200_000)
    args = ap.parse_args()
    models = {}
    for spec in args.models:
        name, rest = spec.split("=", 1)
        sources = [(Path(f), t, k[0] if k else None)             # a KEY may hold ":" (model:estimator)
                   for f, t, *k in (src.split(":", 2) for src in rest.split(","))]
        models[name] = sets(sources, args.seeds)
    first = next(iter(models.values()))
    spread = np.cov((first - first.mean(0)).T)
    draws = np.random.default_rng(0).multivariate_normal(np.zeros(len(NAMES)), spread, args.draws)
    print("| model | " + " | ".join(f"{n} mean" for n in NAMES) + " | sets meeting every target | fresh-pair rate |")
    print("|---" * (len(NAMES) + 3) + "|")
    for name, v in models.items():
        mean = v.mean(0)
        print(f"| {name} | " + " | ".join(f"{m:.4f}" for m in mean)
              + f" | {int(meets_all(v).sum())} of {len(args.seeds)} | {meets_all(mean + draws).mean():.2f} |")


if __name__ == "__main__":
    main()
