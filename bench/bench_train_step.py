"""Training steps per second of one method as ``causal-predict train`` runs it, against the same step
with the regulariser's counterfactual scenes encoded for every agent instead of the ego alone, in turns.

Contrastive and ranking need only the ego's encoding of each counterfactual scene, so
``Forecaster.encode(..., only=EGO)`` runs the last social layer for one query (every agent is still a
key). A step is the whole of one training step: loss, backward, clipping, Adam.

    .venv/bin/python bench/bench_train_step.py --config configs/ranking.yaml [--batches 30] [--out F]
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from bench_labels import machine
from causal_predict_ros.model import checkpoint
from causal_predict_ros.model.autobots import Forecaster
from causal_predict_ros.sim.scene_set import load_scenes
from causal_predict_ros.train import config as train_config
from causal_predict_ros.train.loop import TrainingObjective


def every_agent(model: Forecaster):
    """model.encode as before the ego-only encoding: every agent, then the requested slot."""
    encode = type(model).encode

    def encode_all(hist, valid, keep=None, only=None):
        memory, origin, rot, pad = encode(model, hist, valid, keep)
        return (memory if only is None else memory[:, :, only:only + 1]), origin, rot, pad
    return encode_all


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=Path("configs/ranking.yaml"))
    ap.add_argument("--batches", type=int, default=30, help="batches, each stepped once per way, in turns")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    cfg = train_config.load(args.config)
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    scenes = load_scenes(Path(cfg.train_data))
    scenes = scenes.take(np.arange(min(len(scenes), args.batches * cfg.batch_size)))
    model = Forecaster(cfg.model)
    if cfg.init:
        model.load_state_dict(checkpoint.load(Path(cfg.init))[0].state_dict())
    model.train()
    objective = TrainingObjective(model, cfg)
    optimiser = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    generator = torch.Generator().manual_seed(cfg.seed)
    ways = {"shipped": type(model).encode.__get__(model), "every_agent": every_agent(model)}
    times = {name: [] for name in ways}
    for b in range(args.batches + 1):               # batch 0 warms up
        idx = np.arange(b * cfg.batch_size, (b + 1) * cfg.batch_size) % len(scenes)
        for name, encode in ways.items():
            model.encode = encode
            t = time.perf_counter()
            loss = objective(scenes, idx, np.random.default_rng([cfg.seed, b]), generator)[0]
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
            optimiser.step()
            if b:
                times[name].append(time.perf_counter() - t)
    del model.encode
    result = {name: {"median_step_ms": round(float(np.median(t)) * 1000, 1),
                     "scenes_per_s": round(cfg.batch_size / float(np.median(t)), 1)} for name, t in times.items()}
    result["every_agent_over_shipped"] = round(float(np.median(times["every_agent"]) /
                                                   np.median(times["shipped"])), 3)
    print(json.dumps(result))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"config": str(args.config), "method": cfg.method, "threads": cfg.threads,
                                        "batch_size": cfg.batch_size, "batches": args.batches,
                                        "torch": torch.__version__, "machine": machine(), **result}, indent=2) + "\n")


if __name__ == "__main__":
    main()
