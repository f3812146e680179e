"""``causal-predict train``: one training run, resumable, optionally under torchrun (DDP over gloo).

The run folder holds ``config.json``, ``metrics.csv`` (one row per epoch), ``last.pt`` (model,
optimiser, epoch, torch's random generators: what ``--resume`` continues from) and ``best.pt`` (the
model with the best validation metric, with its metadata: what the shipped models are copied from).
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
from ..evaluation.metrics import all_agent_scores, evaluate
from ..files import write_json
from ..model import checkpoint
from ..model.autobots import Forecaster, ModelConfig
from ..model.effect_head import grow_prior
from ..model.predictor import Predictor
from ..sim.scene_set import PresentRemoval, SceneSet, load_scenes
from . import losses
from .config import HEAD_CATEGORY_WEIGHTS, LABEL_FREE, TrainConfig, category_weighted
from .data import batches, counterfactual_batch, pack_counterfactuals, to_tensors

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


def scene_factors(n: int, cfg: TrainConfig, rng) -> np.ndarray | None:
    """(n, 2) factors on x and y for the n scenes of a batch that carry a prediction loss (the real batch
    of sim-to-real, and the simulated one of vanilla and augment; not the simulated scenes of the
    contrastive and ranking regularisers); None, with no random draw, when neither option is on, so that
    such a run keeps its random stream.

    ``mirror_prob``: -1 on y for each scene with that probability. The models see each moving agent in
    its own frame, so turning a scene changes little, but mirroring does; the simulator's rules are
    symmetric, whether real crowds are (people keep to one side) is what a run with it measures. A
    mirror keeps every effect label (they are distances).
    ``scale_range`` > 1: then both axes times a factor drawn log-uniformly from [1/scale_range,
    scale_range] (the crowd s times larger at the same frame rate: speeds, accelerations and spacings
    all times s). The labels would not scale with it, which is why the config refuses it where they are
    read."""
    if cfg.mirror_prob == 0 and cfg.scale_range == 1:
        return None
    factors = np.ones((n, 2), np.float32)
    if cfg.mirror_prob > 0:
        factors[rng.random(n) < cfg.mirror_prob, 1] = -1.0
    if cfg.scale_range > 1:
        factors *= np.exp(rng.uniform(-1.0, 1.0, n) * np.log(cfg.scale_range))[:, None].astype(np.float32)
    return factors


def _transformed(tracks: np.ndarray, factors: np.ndarray | None, rows=slice(None)) -> np.ndarray:
    """``tracks`` (B, ..., 2), one per batch row ``rows``, times that row's ``factors`` (scene_factors)."""
    if factors is None:
        return tracks
    f = factors[rows]
    return tracks * f.reshape((len(f),) + (1,) * (tracks.ndim - 2) + (2,)).astype(tracks.dtype)


def head_pair_weights(true: np.ndarray, category: np.ndarray | None, cfg: TrainConfig) -> torch.Tensor:
    """(B, N, N) weights of the effect head's loss: 0 where unlabelled, the config's weight of the pair's
    category where it has one, 1 on non-causal pairs."""
    weight = np.isfinite(true).astype(np.float32)
    if category is not None:
        for code, name in HEAD_CATEGORY_WEIGHTS.items():
            weight[category == code] *= getattr(cfg, name)
    return torch.from_numpy(weight)


def _hide(past: np.ndarray, hidden: np.ndarray) -> np.ndarray:
    return np.where(hidden[..., None], np.nan, past).astype(np.float32)


def _parameter_groups(model: Forecaster, cfg: TrainConfig) -> list[dict]:
    """The trainable parameters, the effect head's in a group of its own when effect_head_lr_scale is set
    (one group otherwise, so that checkpoints of earlier runs resume as they were written)."""
    trainable = [(name, p) for name, p in model.named_parameters() if p.requires_grad]
    if cfg.effect_head_lr_scale == 1:
        return [{"params": [p for _, p in trainable]}]
    head = [p for name, p in trainable if name.startswith("effect_head.")]
    rest = [p for name, p in trainable if not name.startswith("effect_head.")]
    return [{"params": rest}, {"params": head, "lr_scale": float(cfg.effect_head_lr_scale)}]


def learning_rate(cfg: TrainConfig, progress: float) -> float:
    """The learning rate after ``progress`` epochs: constant, or with ``lr_schedule: cosine`` falling from
    lr to lr_final along half a cosine over the run's epochs (a function of the step alone, so that a
    resumed run continues the same curve)."""
    if cfg.lr_schedule == "constant":
        return cfg.lr
    final = cfg.lr * cfg.lr_final_ratio
    return final + 0.5 * (cfg.lr - final) * (1 + np.cos(np.pi * min(progress / cfg.epochs, 1.0)))


@contextmanager
def dropout_off(model):
    """Passes without dropout (gradients still flow): for comparisons that should see only the removal."""
    training = model.training
    model.eval()
    try:
        yield
    finally:
        model.train(training)


def _regulariser(model, cfg: TrainConfig, scenes: SceneSet, idx, memory, hidden, rng, generator, factual,
                 factors=None):
    """The contrastive or ranking loss over the ego's embeddings in factual and counterfactual scenes.
    ``factual``: the (past, valid) tensors the factual ``memory`` was encoded from (``memory`` None: the
    factual scenes are encoded here, without dropout, as with compare_without_dropout); ``factors``: how
    the factual scenes were mirrored (scene_factors, never scaled here; their counterfactuals are too)."""
    rows, agents = counterfactual_batch(scenes, idx, cfg.cf_per_scene, rng)
    if rows.size == 0:           # no counterfactual: exactly zero, still part of the graph (DDP)
        return sum(p.sum() for p in model.parameters()) * 0.0 if memory is None else memory.sum() * 0.0
    assert scenes.cf is not None and scenes.effects is not None     # training sets carry both (load_scenes)
    cf_past = _transformed(scenes.cf[idx[rows], agents, :, :OBS_FRAMES], factors, rows)
    past, valid = to_tensors(_hide(cf_past, hidden[rows]))
    without_dropout = cfg.compare_without_dropout or memory is None         # None: no factual pass yet
    with dropout_off(model) if without_dropout else nullcontext():
        if without_dropout:                                                  # the factual pass again, without it
            memory = model.encode(*factual, only=EGO)[0][:, 0]                # (B, 1, T, d): slot EGO alone
            anchor = model.embedding(memory[:, 0])                            # (B, p)
        else:
            anchor = model.embedding(memory[:, 0, EGO])                       # (B, p)
        cf_memory = model.encode(past, valid, only=EGO)[0][:, 0, 0]          # (M, T, d)
        cf_emb = model.embedding(cf_memory)                                   # (M, p)
    packed, eff, valid_k = pack_counterfactuals(len(idx), rows, cf_emb, scenes.effects[idx[rows], EGO, agents])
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

    def forward(self, scenes: SceneSet, idx, rng, generator, sim: SceneSet | None = None, sim_idx=None):
        """(loss, prediction loss, regulariser, head loss, stats) of one batch; with ``sim`` (sim-to-real)
        the real batch gives the prediction loss and ``sim_idx`` of ``sim`` the method's part."""
        if sim is None:
            return self._batch(scenes, idx, rng, generator, self.cfg.method)
        model, cfg = self.model, self.cfg
        loss, pred, _, _, stats = self._batch(scenes, idx, rng, generator, "baseline")
        if cfg.method in ("vanilla", "augment"):
            causal = self._batch(sim, sim_idx, rng, generator, "baseline" if cfg.method == "vanilla" else "augment")[1]
            loss = loss + causal
        else:                                                  # contrastive, ranking: the regulariser alone
            hidden = late_starts(sim.present[sim_idx].shape, cfg.late_start_prob, rng)
            factual = to_tensors(_hide(sim.past[sim_idx], hidden))
            causal = _regulariser(model, cfg, sim, sim_idx, None, hidden, rng, generator, factual)
            loss = loss + cfg.regulariser_weight * causal
        return loss, pred, causal, pred * 0.0, stats

    def _batch(self, scenes: SceneSet, idx, rng, generator, method: str):
        model, cfg = self.model, self.cfg
        if cfg.size_buckets:                              # scenes of many sizes: no pass over padding slots
            scenes, idx = scenes.take(idx).trimmed(), np.arange(len(idx))
        hidden = late_starts(scenes.present[idx].shape, cfg.late_start_prob, rng)
        factors = scene_factors(len(idx), cfg, rng)
        seen = _hide(_transformed(scenes.past[idx], factors), hidden)
        past, valid = to_tensors(seen)
        future = torch.from_numpy(_transformed(scenes.future[idx], factors))
        target = torch.from_numpy(scenes.present[idx] & np.isfinite(scenes.future[idx]).all((-1, -2)))
        prior = None
        if cfg.effect_head_weight > 0 and cfg.model.effect_prior:     # from what the model sees: late starts hidden
            lag = int(rng.integers(0, cfg.effect_prior_lag + 1)) if cfg.effect_prior_lag else 0
            prior = torch.from_numpy(model.prior_settings().effects(seen[:, :, :seen.shape[2] - lag]))
        out = model(past, valid, with_effects=cfg.effect_head_weight > 0, prior=prior)
        pred, stats = losses.prediction_loss(out, future, target, cfg.ade_fde_weight)
        reg = head = pred * 0.0
        if cfg.effect_head_weight > 0:
            assert scenes.effects is not None       # run() refuses a training set without labels
            true = scenes.effects[idx].astype(np.float32)
            pair_weight = head_pair_weights(true, None if scenes.category is None else scenes.category[idx], cfg)
            head = losses.effect_head_loss(out["effects"], torch.from_numpy(true), pair_weight,
                                           cfg.effect_head_log_weight)
        if method in ("augment", "counterfactual"):
            # augment: one scene without a non-causal neighbour; counterfactual: cf_per_scene scenes
            # without any neighbour, causal ones included, so the forecasts learn each removal's effect.
            if method == "augment":
                rows, agents = _augment_batch(scenes, idx, rng)
            else:
                rows, agents = counterfactual_batch(scenes, idx, cfg.cf_per_scene, rng)
            if rows.size:
                assert scenes.cf is not None    # a training set carries its counterfactuals (load_scenes)
                cf = _transformed(scenes.cf[idx[rows], agents].astype(np.float32), factors, rows)    # (M, N, 20, 2)
                cf_past, cf_valid = to_tensors(_hide(cf[:, :, :OBS_FRAMES], hidden[rows]))
                cf_target = torch.from_numpy(np.isfinite(cf[:, :, OBS_FRAMES:]).all((-1, -2)))
                cf_future = torch.from_numpy(cf[:, :, OBS_FRAMES:])
                cf_out = model(cf_past, cf_valid)
                aug, _ = losses.prediction_loss(cf_out, cf_future, cf_target, cfg.ade_fde_weight)
                pred = (pred + aug) / 2
                if method == "counterfactual" and cfg.effect_weight > 0:
                    reg = losses.effect_loss(out["mu"][rows, 0], cf_out["mu"][:, 0], future[rows], cf_future,
                                             cf_target & target[rows])
        elif method in ("contrastive", "ranking"):
            reg = _regulariser(model, cfg, scenes, idx, out["memory"], hidden, rng, generator, (past, valid), factors)
        weight = cfg.effect_weight if method == "counterfactual" else cfg.regulariser_weight
        return pred + weight * reg + cfg.effect_head_weight * head, pred, reg, head, stats


def _validate(predictor: Predictor, val: SceneSet, cfg: TrainConfig) -> dict:
    """Validation metrics: of the ego of val_scenes scenes; with one_scene_per_window, of every complete
    agent of every window (the benchmark protocol), which has no causal labels to score."""
    if not cfg.one_scene_per_window:
        return evaluate(predictor, val, max_scenes=cfg.val_scenes, seed=0, others_only=False)
    scores = all_agent_scores(predictor, val)
    return {"scenes": len(val), "scored": scores["agents"], "ade": scores["ade"], "fde": scores["fde"],
            **{k: None for k in ("ace", "ace_nc", "ace_dc", "ace_ic")}}


def _open_log(path: Path, resume: bool):
    # An empty log is a fresh one: a run stopped before its first epoch ended may have left no header.
    fresh = not (resume and path.exists() and path.stat().st_size > 0)
    f = open(path, "w" if fresh else "a", newline="")
    writer = csv.DictWriter(f, fieldnames=METRIC_FIELDS)
    if fresh:
        writer.writeheader()
        f.flush()
    return f, writer


def run(cfg: TrainConfig, out: Path, resume: bool = False, progress: bool = True, command: str | None = None) -> dict:
    """Train; returns the best validation metrics (on rank 0). ``command``: what the model files record as
    the command that trained them (default: this process's command line)."""
    rank, world = distributed.init()
    torch.set_num_threads(cfg.threads)
    out = Path(out)
    torch.manual_seed(cfg.seed)
    train = load_scenes(Path(cfg.train_data), one_per_window=cfg.one_scene_per_window,
                        max_agents=cfg.max_scene_agents)
    if cfg.max_train_scenes:
        train = train.take(np.arange(min(cfg.max_train_scenes, len(train))))
    val = load_scenes(Path(cfg.val_data), one_per_window=cfg.one_scene_per_window)
    if cfg.select_on == "ace" and (val.cf is None or val.effects is None):
        raise DatasetError(f"{cfg.val_data}: no causal labels to select on ACE; use select_on: ade")
    # The labelled data the method's causal part reads: the simulated batches in sim-to-real, else train.
    sim = load_scenes(Path(cfg.sim_data)) if cfg.sim_data else None
    causal, causal_path = (sim, cfg.sim_data) if sim is not None else (train, cfg.train_data)
    if cfg.method in ("augment", "counterfactual") and (isinstance(causal.cf, PresentRemoval) or (
            causal.cf is not None and not np.isfinite(causal.cf[:64, :, :, OBS_FRAMES:]).any())):  # an older convert
        # A converted bag's counterfactual scenes have pasts only: nothing for these methods to train on.
        raise DatasetError(f"{causal_path}: its counterfactual scenes have no futures; method {cfg.method} "
                           f"needs simulated datasets")
    if cfg.method not in LABEL_FREE and (causal.cf is None or causal.effects is None):
        # A converted bag without ground truth has tracks only: enough for the prediction loss alone.
        raise DatasetError(f"{causal_path}: no causal labels (a converted bag without ground truth?); "
                           f"method {cfg.method} needs them, baseline does not")
    if cfg.effect_head_weight > 0 and (train.effects is None or train.removal != "present"):
        # The head estimates what happens if a person is gone from now on: present-removal labels.
        raise DatasetError(f"{cfg.train_data}: effect_head_weight needs present-removal labels "
                           f"(sim generate --removal present, or a bag recorded with ground truth), "
                           f"not {train.removal or 'none'}")
    if train.category is None and category_weighted(cfg):
        raise DatasetError(f"{cfg.train_data}: {', '.join(category_weighted(cfg))} need the labels' categories, "
                           f"which this dataset lacks")
    model = Forecaster(cfg.model)
    if cfg.init:
        init_model, _ = checkpoint.load(Path(cfg.init))
        # A model without an effect head may start one that has it: the head then starts untrained.
        headless = not init_model.cfg.effect_head
        # The prior's ORCA resolution and heading rule are no weights: a head trained with one may go on
        # with another (the learned rule's network excepted). A head may grow to read more prior guesses
        # (effect_head.grow_prior: it starts as it was).
        old = init_model.cfg
        grows = bool(old.effect_prior) and old.effect_prior < cfg.model.effect_prior
        if (old.effect_prior_heading == "learned") != (cfg.model.effect_prior_heading == "learned"):
            raise ConfigError(f"init checkpoint {cfg.init} has heading rule {old.effect_prior_heading!r} and this "
                              f"run {cfg.model.effect_prior_heading!r}: the learned rule's network comes with a "
                              f"model (tools/fit_heading_net.py)")
        target = replace(cfg.model, effect_prior_steps=old.effect_prior_steps,
                         effect_prior_heading=old.effect_prior_heading,
                         effect_prior=old.effect_prior if grows else cfg.model.effect_prior)
        same = old == (replace(target, effect_head=0, effect_prior=0) if headless else target)
        if not same:
            raise ConfigError(f"init checkpoint {cfg.init} has a different model config than this run")
        state = init_model.state_dict()
        if grows:
            state = grow_prior(state, old.d_model, OBS_FRAMES, old.effect_prior, cfg.model.effect_prior,
                               prefix="effect_head.")
        model.load_state_dict(state, strict=not headless or not cfg.model.effect_head)
    if cfg.freeze_projection:
        model.projection.requires_grad_(False)
    if model.heading_net is not None:                  # trained apart (train/heading.py), never here
        model.heading_net.requires_grad_(False)
    optimiser = torch.optim.Adam(_parameter_groups(model, cfg), lr=cfg.lr, weight_decay=cfg.weight_decay)
    start_epoch, best, resumed_rng = 0, {"value": float("inf")}, None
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
        resumed_rng = blob["extra"].get("torch_rng")          # absent in checkpoints before 2026-12-20
    elif rank == 0:
        write_json(out / "config.json", cfg.to_dict())
    train_sizes = train.sizes() if cfg.size_buckets else None
    objective: torch.nn.Module = TrainingObjective(model, cfg)
    if world > 1:
        objective = torch.nn.parallel.DistributedDataParallel(objective, find_unused_parameters=True)
    log_file, log = _open_log(out / "metrics.csv", resume) if rank == 0 else (None, None)
    generator = torch.Generator().manual_seed(cfg.seed + rank)
    if resumed_rng is not None and world == 1:
        # Dropout draws from torch's global generator, the contrastive loss from this one: both go on
        # where the interrupted run left them, so that a resumed run ends where an uninterrupted one does.
        # (Under torchrun only rank 0's states are saved: the ranks then start theirs anew.)
        torch.set_rng_state(resumed_rng["global"])
        generator.set_state(resumed_rng["loss"])
    from tqdm import tqdm
    try:
        for epoch in range(start_epoch, cfg.epochs):
            rng = np.random.default_rng([cfg.seed, epoch])
            model.train()
            chunks = batches(len(train), cfg.batch_size, rng, rank, world, sizes=train_sizes)
            sums = np.zeros(5)
            t0 = time.time()
            bar = tqdm(chunks, desc=f"{cfg.method} epoch {epoch + 1}/{cfg.epochs}", disable=not progress or rank)
            for step, idx in enumerate(bar):
                rng_batch = np.random.default_rng([cfg.seed, epoch, int(idx[0])])
                sim_idx = None if sim is None else rng_batch.choice(len(sim), min(cfg.sim_batch_size, len(sim)),
                                                                    replace=False)
                loss, pred, reg, head, stats = objective(train, idx, rng_batch, generator, sim, sim_idx)
                for group in optimiser.param_groups:
                    group["lr"] = learning_rate(cfg, epoch + step / len(chunks)) * group.get("lr_scale", 1.0)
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
            metrics = _validate(Predictor(model), val, cfg)
            model.train()
            n = max(len(chunks), 1)
            row = {"epoch": epoch + 1, "loss": sums[0] / n, "pred_loss": sums[1] / n, "reg_loss": sums[2] / n,
                   "head_loss": sums[3] / n, "train_ade": sums[4] / n, "val_ade": metrics["ade"],
                   "val_fde": metrics["fde"],
                   "val_ace": metrics["ace"], "val_ace_nc": metrics["ace_nc"], "val_ace_dc": metrics["ace_dc"],
                   "val_ace_ic": metrics["ace_ic"], "scenes_per_s": len(chunks) * cfg.batch_size * world / epoch_s,
                   "epoch_s": epoch_s, "lr": learning_rate(cfg, epoch + 1)}
            assert log is not None and log_file is not None     # rank 0 opened them
            log.writerow(row)
            log_file.flush()
            value = metrics[cfg.select_on]
            meta = {"method": cfg.method, "epoch": epoch + 1, "train_data": cfg.train_data, "val_data": cfg.val_data,
                    "train_removal": train.removal, "sim_data": cfg.sim_data,
                    "val_metrics": {k: v for k, v in metrics.items() if not k.startswith("_")},
                    "config": cfg.to_dict(), "command": command or " ".join(["causal-predict"] + sys.argv[1:])}
            if value < best["value"]:
                best = {"value": value, "epoch": epoch + 1}
                checkpoint.save(out / "best.pt", model, meta)
            checkpoint.save(last, model, meta, extra={
                "optimiser": optimiser.state_dict(), "epoch": epoch + 1, "best": best,
                "torch_rng": {"global": torch.get_rng_state(), "loss": generator.get_state()}})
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
