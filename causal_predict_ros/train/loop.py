"""``causal-predict train``: one training run, resumable, optionally under torchrun (DDP over gloo).

The run folder holds ``config.json``, ``metrics.csv`` (one row per epoch), ``last.pt`` (model,
optimiser, epoch: what ``--resume`` continues from) and ``best.pt`` (the model with the best
validation metric, with its metadata: what the shipped models are copied from).
"""
from __future__ import annotations

import csv
import sys
import time
from contextlib import contextmanager, nullcontext
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from .. import distributed
from ..constants import EGO, NON_CAUSAL_MAX, OBS_FRAMES
from ..errors import ConfigError, DatasetError, ModelLoadError
from ..evaluation.metrics import evaluate
from ..files import write_json
from ..model import checkpoint
from ..model.autobots import Forecaster, ModelConfig
from ..model.predictor import Predictor
from ..sim.prior import prior_effects
from ..sim.scene_set import PresentRemoval, SceneSet, load_scenes
from . import losses
from .config import TrainConfig
from .data import batches, counterfactual_batch, to_tensors

METRIC_FIELDS = ["epoch", "loss", "pred_loss", "reg_loss", "head_loss", "train_ade", "val_ade", "val_fde", "val_ace",
                 "val_ace_nc", "val_ace_dc", "val_ace_ic", "scenes_per_s", "epoch_s", "lr"]


def late_starts(shape, prob: float, rng) -> np.ndarray:
    """(B, N, 8) bool: history steps to hide. Each neighbour (never the ego) is, with probability
    ``prob``, a track that began late: its first 1-7 observed steps are hidden. Live trackers start
    tracks mid-scene all the time; the simulator's scenes never do."""
    B, N = shape
    late = rng.random((B, N)) < prob
    late[:, EGO] = False
    first = rng.integers(1, OBS_FRAMES, size=(B, N))
    return late[..., None] & (np.arange(OBS_FRAMES) < first[..., None])


def _hide(past: np.ndarray, hidden: np.ndarray) -> np.ndarray:
    return np.where(hidden[..., None], np.nan, past).astype(np.float32)


@contextmanager
def dropout_off(model):
    """Passes without dropout (gradients still flow): for comparisons that should see only the removal."""
    training = model.training
    model.eval()
    try:
        yield
    finally:
        model.train(training)


def _regulariser(model, cfg: TrainConfig, scenes: SceneSet, idx, memory, hidden, rng, generator, factual):
    """The contrastive or ranking loss over the ego's embeddings in factual and counterfactual scenes.
    ``factual``: the (past, valid) tensors the factual ``memory`` was encoded from."""
    rows, agents = counterfactual_batch(scenes, idx, cfg.cf_per_scene, rng)
    if rows.size == 0:
        return memory.sum() * 0.0
    assert scenes.cf is not None and scenes.effects is not None     # training sets carry both (load_scenes)
    past, valid = to_tensors(_hide(scenes.cf[idx[rows], agents, :, :OBS_FRAMES], hidden[rows]))
    with dropout_off(model) if cfg.compare_without_dropout else nullcontext():
        if cfg.compare_without_dropout:                                      # the factual pass again, without it
            memory = model.encode(*factual, only=EGO)[0][:, 0]                # (B, 1, T, d): slot EGO alone
            anchor = model.embedding(memory[:, 0])                            # (B, p)
        else:
            anchor = model.embedding(memory[:, 0, EGO])                       # (B, p)
        cf_memory = model.encode(past, valid, only=EGO)[0][:, 0, 0]          # (M, T, d)
        cf_emb = model.embedding(cf_memory)                                   # (M, p)
    B, K = len(idx), int(np.bincount(rows, minlength=len(idx)).max())
    slot = np.concatenate([np.arange(c) for c in np.bincount(rows, minlength=len(idx))])
    packed = torch.zeros(B, K, cf_emb.shape[-1])
    packed[rows, slot] = cf_emb
    eff = torch.zeros(B, K)
    eff[rows, slot] = torch.from_numpy(scenes.effects[idx[rows], EGO, agents].astype(np.float32))
    valid_k = torch.zeros(B, K, dtype=torch.bool)
    valid_k[rows, slot] = True
    if cfg.method == "contrastive":
        return losses.contrastive_loss(anchor, packed, eff, valid_k, cfg.temperature, generator)
    return losses.ranking_loss(anchor, packed, eff, valid_k, cfg.margin, cfg.pair_min_gap, cfg.pair_max_gap,
                               cfg.ranking_relative)


def _augment_batch(scenes: SceneSet, idx, rng):
    """Per scene, one counterfactual scene without a non-causal neighbour of the ego (if it has one)."""
    rows, agents = [], []
    for r, s in enumerate(idx):
        assert scenes.effects is not None       # a training set carries its labels (load_scenes)
        nc = np.flatnonzero(scenes.present[s] & (scenes.effects[s, EGO] <= NON_CAUSAL_MAX))
        nc = nc[nc != EGO]
        if nc.size:
            rows.append(r)
            agents.append(int(rng.choice(nc)))
    return np.array(rows, dtype=np.int64), np.array(agents, dtype=np.int64)


class TrainingObjective(torch.nn.Module):
    """The whole loss of one batch as a module, so that DistributedDataParallel sees every forward."""

    def __init__(self, model: Forecaster, cfg: TrainConfig):
        super().__init__()
        self.model, self.cfg = model, cfg

    def forward(self, scenes: SceneSet, idx, rng, generator):
        model, cfg = self.model, self.cfg
        hidden = late_starts(scenes.present[idx].shape, cfg.late_start_prob, rng)
        seen = _hide(scenes.past[idx], hidden)
        past, valid = to_tensors(seen)
        future = torch.from_numpy(scenes.future[idx])
        target = torch.from_numpy(scenes.present[idx] & np.isfinite(scenes.future[idx]).all((-1, -2)))
        prior = None
        if cfg.effect_head_weight > 0 and cfg.model.effect_prior:     # from what the model sees: late starts hidden
            prior = torch.from_numpy(prior_effects(seen, cfg.model.effect_prior))
        out = model(past, valid, with_effects=cfg.effect_head_weight > 0, prior=prior)
        pred, stats = losses.prediction_loss(out, future, target, cfg.ade_fde_weight)
        reg = head = pred * 0.0
        if cfg.effect_head_weight > 0:
            assert scenes.effects is not None       # run() refuses a training set without labels
            true = torch.from_numpy(scenes.effects[idx].astype(np.float32))
            head = losses.effect_head_loss(out["effects"], true, torch.isfinite(true), cfg.effect_head_log_weight)
        if cfg.method in ("augment", "counterfactual"):
            # augment: one scene without a non-causal neighbour; counterfactual: cf_per_scene scenes
            # without any neighbour, causal ones included, so the forecasts learn each removal's effect.
            if cfg.method == "augment":
                rows, agents = _augment_batch(scenes, idx, rng)
            else:
                rows, agents = counterfactual_batch(scenes, idx, cfg.cf_per_scene, rng)
            if rows.size:
                assert scenes.cf is not None    # a training set carries its counterfactuals (load_scenes)
                cf = scenes.cf[idx[rows], agents].astype(np.float32)               # (M, N, 20, 2)
                cf_past, cf_valid = to_tensors(_hide(cf[:, :, :OBS_FRAMES], hidden[rows]))
                cf_target = torch.from_numpy(np.isfinite(cf[:, :, OBS_FRAMES:]).all((-1, -2)))
                cf_future = torch.from_numpy(cf[:, :, OBS_FRAMES:])
                cf_out = model(cf_past, cf_valid)
                aug, _ = losses.prediction_loss(cf_out, cf_future, cf_target, cfg.ade_fde_weight)
                pred = (pred + aug) / 2
                if cfg.method == "counterfactual" and cfg.effect_weight > 0:
                    reg = losses.effect_loss(out["mu"][rows, 0], cf_out["mu"][:, 0], future[rows], cf_future,
                                             cf_target & target[rows])
        elif cfg.method in ("contrastive", "ranking"):
            reg = _regulariser(model, cfg, scenes, idx, out["memory"], hidden, rng, generator, (past, valid))
        weight = cfg.effect_weight if cfg.method == "counterfactual" else cfg.regulariser_weight
        return pred + weight * reg + cfg.effect_head_weight * head, pred, reg, head, stats


def _open_log(path: Path, resume: bool):
    # An empty log is a fresh one: a run stopped before its first epoch ended may have left no header.
    fresh = not (resume and path.exists() and path.stat().st_size > 0)
    f = open(path, "w" if fresh else "a", newline="")
    writer = csv.DictWriter(f, fieldnames=METRIC_FIELDS)
    if fresh:
        writer.writeheader()
        f.flush()
    return f, writer


def run(cfg: TrainConfig, out: Path, resume: bool = False, progress: bool = True) -> dict:
    """Train; returns the best validation metrics (on rank 0)."""
    rank, world = distributed.init()
    torch.set_num_threads(cfg.threads)
    out = Path(out)
    torch.manual_seed(cfg.seed)
    train = load_scenes(Path(cfg.train_data))
    if cfg.max_train_scenes:
        train = train.take(np.arange(min(cfg.max_train_scenes, len(train))))
    val = load_scenes(Path(cfg.val_data))
    if cfg.select_on == "ace" and (val.cf is None or val.effects is None):
        raise DatasetError(f"{cfg.val_data}: no causal labels to select on ACE; use select_on: ade")
    if cfg.method in ("augment", "counterfactual") and (isinstance(train.cf, PresentRemoval) or (
            train.cf is not None and not np.isfinite(train.cf[:64, :, :, OBS_FRAMES:]).any())):   # an older convert
        # A converted bag's counterfactual scenes have pasts only: nothing for these methods to train on.
        raise DatasetError(f"{cfg.train_data}: its counterfactual scenes have no futures; method {cfg.method} "
                           f"needs simulated datasets")
    if cfg.method != "baseline" and (train.cf is None or train.effects is None):
        # A converted bag without ground truth has tracks only: enough for the prediction loss alone.
        raise DatasetError(f"{cfg.train_data}: no causal labels (a converted bag without ground truth?); "
                           f"method {cfg.method} needs them, baseline does not")
    if cfg.effect_head_weight > 0 and (train.effects is None or train.removal != "present"):
        # The head estimates what happens if a person is gone from now on: present-removal labels.
        raise DatasetError(f"{cfg.train_data}: effect_head_weight needs present-removal labels "
                           f"(sim generate --removal present, or a bag recorded with ground truth), "
                           f"not {train.removal or 'none'}")
    model = Forecaster(cfg.model)
    if cfg.init:
        init_model, _ = checkpoint.load(Path(cfg.init))
        # A model without an effect head may start one that has it: the head then starts untrained.
        headless = not init_model.cfg.effect_head
        same = init_model.cfg == (replace(cfg.model, effect_head=0, effect_prior=0) if headless else cfg.model)
        if not same:
            raise ConfigError(f"init checkpoint {cfg.init} has a different model config than this run")
        model.load_state_dict(init_model.state_dict(), strict=not headless or not cfg.model.effect_head)
    if cfg.freeze_projection:
        model.projection.requires_grad_(False)
    optimiser = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=cfg.lr,
                                 weight_decay=cfg.weight_decay)
    start_epoch, best = 0, {"value": float("inf")}
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
    last = out / "last.pt"
    if resume and last.exists():
        blob = checkpoint.read(last)
        if "extra" not in blob:
            raise ModelLoadError(f"{last}: a model file, not a training checkpoint (no optimiser state)")
        if ModelConfig.from_dict(blob.get("config", {})) != cfg.model:
            raise ConfigError(f"{last} was trained with another model config than this run's")
        model.load_state_dict(blob["state_dict"])
        try:
            optimiser.load_state_dict(blob["extra"]["optimiser"])
        except ValueError:          # torch's signal for parameter groups that do not match
            raise ConfigError(f"{last}: its optimiser state does not fit this run's trainable parameters "
                              f"(was freeze_projection changed?)") from None
        start_epoch, best = int(blob["extra"]["epoch"]), dict(blob["extra"]["best"])
    elif rank == 0:
        write_json(out / "config.json", cfg.to_dict())
    objective: torch.nn.Module = TrainingObjective(model, cfg)
    if world > 1:
        objective = torch.nn.parallel.DistributedDataParallel(objective, find_unused_parameters=True)
    log_file, log = _open_log(out / "metrics.csv", resume) if rank == 0 else (None, None)
    generator = torch.Generator().manual_seed(cfg.seed + rank)
    from tqdm import tqdm
    try:
        for epoch in range(start_epoch, cfg.epochs):
            rng = np.random.default_rng([cfg.seed, epoch])
            model.train()
            chunks = batches(len(train), cfg.batch_size, rng, rank, world)
            sums = np.zeros(5)
            t0 = time.time()
            bar = tqdm(chunks, desc=f"{cfg.method} epoch {epoch + 1}/{cfg.epochs}", disable=not progress or rank)
            for idx in bar:
                rng_batch = np.random.default_rng([cfg.seed, epoch, int(idx[0])])
                loss, pred, reg, head, stats = objective(train, idx, rng_batch, generator)
                optimiser.zero_grad(set_to_none=True)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
                optimiser.step()
                sums += [loss.item(), pred.item(), reg.item(), head.item(), stats["ade"]]
                bar.set_postfix(loss=f"{loss.item():.3f}", ade=f"{stats['ade']:.3f}")
            epoch_s = time.time() - t0
            if rank != 0:
                continue
            model.eval()
            metrics = evaluate(Predictor(model), val, max_scenes=cfg.val_scenes, seed=0, others_only=False)
            model.train()
            n = max(len(chunks), 1)
            row = {"epoch": epoch + 1, "loss": sums[0] / n, "pred_loss": sums[1] / n, "reg_loss": sums[2] / n,
                   "head_loss": sums[3] / n, "train_ade": sums[4] / n, "val_ade": metrics["ade"],
                   "val_fde": metrics["fde"],
                   "val_ace": metrics["ace"], "val_ace_nc": metrics["ace_nc"], "val_ace_dc": metrics["ace_dc"],
                   "val_ace_ic": metrics["ace_ic"], "scenes_per_s": len(chunks) * cfg.batch_size * world / epoch_s,
                   "epoch_s": epoch_s, "lr": cfg.lr}
            assert log is not None and log_file is not None     # rank 0 opened them
            log.writerow(row)
            log_file.flush()
            value = metrics[cfg.select_on]
            meta = {"method": cfg.method, "epoch": epoch + 1, "train_data": cfg.train_data, "val_data": cfg.val_data,
                    "train_removal": train.removal, "val_metrics": {k: v for k, v in metrics.items()
                                                                    if not k.startswith("_")},
                    "config": cfg.to_dict(), "command": " ".join(["causal-predict"] + sys.argv[1:])}
            if value < best["value"]:
                best = {"value": value, "epoch": epoch + 1}
                checkpoint.save(out / "best.pt", model, meta)
            checkpoint.save(last, model, meta, extra={"optimiser": optimiser.state_dict(), "epoch": epoch + 1,
                                                      "best": best})
            if cfg.keep_epochs:
                checkpoint.save(out / f"epoch_{epoch + 1}.pt", model, meta)     # a learning curve to test
            ace = "" if metrics["ace"] is None else f" ACE {metrics['ace']:.4f}"     # None: data without labels
            print(f"epoch {epoch + 1}: val ADE {metrics['ade']:.3f} FDE {metrics['fde']:.3f}{ace} ({epoch_s:.0f} s)",
                  flush=True)
    finally:
        if log_file:
            log_file.close()
        distributed.shutdown(world)
    if rank == 0:
        write_json(out / "best.json", best)
    return best
