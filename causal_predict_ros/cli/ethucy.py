"""``causal-predict ethucy {prepare,baselines,experiments,table}``: the ETH-UCY benchmark."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from ..errors import UsageError
from ..files import write_json

DEFAULT_ROOT = Path("../shared/data/ethucy")


def add_parser(sub) -> None:
    p = sub.add_parser("ethucy", help="the ETH-UCY benchmark: datasets of its folds, baselines, sim-to-real runs")
    s = p.add_subparsers(dest="ethucy_command", metavar="ETHUCY_COMMAND", required=True)

    prep = s.add_parser("prepare", help="write each fold's train/val/test windows as dataset folders",
                        description="Read the five leave-one-scene-out folds from the benchmark's text files and "
                                    "write OUT/<fold>/{train,val,test} (train at a fraction as train_<pct>), the "
                                    "dataset layout `bag convert` writes. Folders already written are kept.")
    _root(prep)
    prep.add_argument("--out", required=True, type=Path, help="folder for the datasets")
    prep.add_argument("--fractions", type=float, nargs="+", default=[1.0],
                      help="fractions of each fold's training windows (default 1.0)")
    prep.add_argument("--folds", nargs="+", help="only these folds (default all five; `all`: every scene's "
                                                   "train and val slices together, for ethucy_all_*)")
    prep.set_defaults(run=cmd_prepare)

    base = s.add_parser("baselines", help="constant and zero velocity on each held-out scene (the protocol check)")
    _root(base)
    base.add_argument("--json", type=Path, help="also write the table here")
    base.set_defaults(run=cmd_baselines)

    exp = s.add_parser("experiments", help="train and test over folds x methods x fractions x seeds (resumable)",
                       description="One run per (fold, method, fraction, seed): trains with configs/ethucy.yaml "
                                   "(or --config), selects the checkpoint on the fold's val/ and scores it once "
                                   "on test/. Each finished run leaves RUN/result.json and is skipped when run "
                                   "again; an interrupted one resumes from its last epoch.")
    exp.add_argument("--data", required=True, type=Path, help="the folder `ethucy prepare` wrote")
    exp.add_argument("--sim-data", type=Path, help="simulated, labelled dataset for the sim-to-real methods")
    exp.add_argument("--out", required=True, type=Path, help="folder of the runs")
    exp.add_argument("--config", type=Path, default=Path("configs/ethucy.yaml"))
    exp.add_argument("--folds", nargs="+", help="default all five")
    exp.add_argument("--methods", nargs="+", default=["baseline", "ranking"])
    exp.add_argument("--fractions", type=float, nargs="+", default=[1.0])
    exp.add_argument("--seeds", type=int, nargs="+", default=[0])
    exp.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a config setting in every run")
    exp.add_argument("--quiet", action="store_true", help="no progress bars")
    exp.set_defaults(run=cmd_experiments)

    tab = s.add_parser("table", help="the runs' test ADE/FDE as a table like the paper's (markdown and JSON)")
    tab.add_argument("--runs", required=True, type=Path, help="the folder `ethucy experiments` wrote")
    _root(tab)
    tab.add_argument("--markdown", type=Path, help="write the table here")
    tab.add_argument("--json", type=Path, help="write the aggregated numbers here")
    tab.set_defaults(run=cmd_table)


def _root(p) -> None:
    p.add_argument("--root", type=Path, default=DEFAULT_ROOT,
                   help=f"the benchmark's folder with eth/ hotel/ univ/ zara1/ zara2/ (default {DEFAULT_ROOT})")


def _folds(names, extra=()):
    from ..ethucy.folds import FOLDS
    bad = sorted(set(names or []) - set(FOLDS) - set(extra))
    if bad:
        raise UsageError(f"unknown fold(s) {', '.join(bad)}; choose among {', '.join((*FOLDS, *extra))}")
    return tuple(names) if names else FOLDS


def _fractions(values):
    for f in values:
        if not 0 < f <= 1:
            raise UsageError(f"a fraction must be in (0, 1], not {f:g}")
    return values


def cmd_prepare(args) -> int:
    from ..ethucy.folds import ALL, prepare
    folds = _folds(args.folds, (ALL,))
    for fraction in _fractions(args.fractions):
        for folder, stats in prepare(args.root, args.out, fraction, folds).items():
            print(f"{folder}: {stats['windows']} windows, {stats['scenes']} scored agents", file=sys.stderr)
    return 0


def cmd_baselines(args) -> int:
    from ..ethucy.folds import baseline_table
    table = baseline_table(args.root)
    if args.json:
        write_json(args.json, table)
    print(json.dumps(table, indent=1))
    return 0


def cmd_experiments(args) -> int:
    from ..ethucy import experiments
    from .train import _override
    grid = experiments.Grid(folds=_folds(args.folds), methods=tuple(args.methods),
                            fractions=tuple(_fractions(args.fractions)), seeds=tuple(args.seeds))
    experiments.run_grid(grid, args.data, args.sim_data, args.out, args.config, _override(args.set),
                         progress=not args.quiet)
    return 0


def cmd_table(args) -> int:
    from ..ethucy import experiments
    from ..ethucy.folds import baseline_table
    summary = experiments.summarise(args.runs)
    cv = baseline_table(args.root) if args.root.exists() else None
    text = experiments.markdown(summary, cv)
    if args.markdown:
        args.markdown.write_text(text)
    if args.json:
        write_json(args.json, summary)
    print(text)
    return 0
