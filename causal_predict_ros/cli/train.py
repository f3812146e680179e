"""``causal-predict train`` and ``causal-predict eval``."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..constants import EFFECT_ESTIMATOR_HELP, EFFECT_ESTIMATORS
from ..errors import DatasetError, UsageError
from ..files import write_json


def _override(items):
    """--set key=value pairs; values parse as JSON where they can (numbers, null, true), else strings."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise UsageError(f"--set expects key=value, got {item!r}")
        key, value = item.split("=", 1)
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def add_parsers(sub) -> None:
    t = sub.add_parser("train", help="train a forecaster (one config file per method)",
                       description="Train a forecaster. Resumable (--resume), and under torchrun each rank "
                                   "trains on its share of the batches (DistributedDataParallel, gloo).")
    t.add_argument("--config", required=True, type=Path, help="YAML or JSON config (see configs/)")
    t.add_argument("--out", required=True, type=Path, help="run folder (checkpoints, metrics.csv)")
    t.add_argument("--resume", action="store_true", help="continue from OUT/last.pt")
    t.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a config setting")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(run=cmd_train)

    e = sub.add_parser("eval", help="evaluate a model on a dataset (ADE, FDE, ACE)")
    e.add_argument("--model", required=True, help="model file or shipped model name")
    e.add_argument("--data", required=True, type=Path, help="dataset folder")
    e.add_argument("--json", type=Path, help="write the metrics here")
    e.add_argument("--plots", type=Path, help="folder for plots (ACE by quantile, estimated vs true effect)")
    e.add_argument("--max-scenes", type=int, help="evaluate a random subset of this many scenes")
    e.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    e.add_argument("--estimator", choices=EFFECT_ESTIMATORS, default="model", help=EFFECT_ESTIMATOR_HELP)
    e.set_defaults(run=cmd_eval)


def cmd_train(args) -> int:
    from ..train import config as train_config
    from ..train.loop import run
    cfg = train_config.load(args.config, _override(args.set))
    for name in ("train_data", "val_data"):
        if not Path(getattr(cfg, name)).exists():
            raise DatasetError(f"{name} {getattr(cfg, name)} does not exist "
                               "(generate it with `causal-predict sim generate`)")
    best = run(cfg, args.out, resume=args.resume, progress=not args.quiet, command=args.command_line)
    print(json.dumps(best))
    return 0


def cmd_eval(args) -> int:
    from ..evaluation.metrics import evaluate
    from ..model.predictor import Predictor
    from ..sim.scene_set import load_scenes
    if args.max_scenes is not None and args.max_scenes < 1:
        raise UsageError("--max-scenes must be positive")
    if args.threads < 1:
        raise UsageError("--threads must be positive")
    predictor = Predictor.load(args.model, threads=args.threads, estimator=args.estimator)
    scenes = load_scenes(args.data)
    metrics = evaluate(predictor, scenes, max_scenes=args.max_scenes)
    pairs = metrics.pop("_pairs", None)
    metrics.update(model=str(args.model), data=str(args.data), estimator=predictor.estimator)
    if args.plots:
        from ..evaluation.plots import effect_scatter, forecast_scenes
        shown = np.arange(min(6, len(scenes)))
        forecast_scenes(scenes.past[shown], scenes.future[shown], predictor.forecast(scenes.past[shown]),
                        args.plots / "forecasts.png", title=f"{args.model} on {args.data}")
        if pairs is not None:
            effect_scatter(pairs, args.plots / "effects.png", title=f"{args.model} on {args.data}")
    if args.json:
        write_json(args.json, metrics)
    print(json.dumps({k: v for k, v in metrics.items() if k != "ace_by_quantile"}))
    return 0
