"""Training batches of a SceneSet (sim/scene_set.py): tensors, index batches, counterfactual samples."""
from __future__ import annotations

import numpy as np
import torch

from ..constants import CAUSAL_MIN, EGO, NON_CAUSAL_MAX
from ..sim.scene_set import SceneSet


def to_tensors(past: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    """Histories with NaN for missing as (positions with zeros, validity mask)."""
    valid = np.isfinite(past).all(-1)
    return torch.from_numpy(np.nan_to_num(past)), torch.from_numpy(valid)


BUCKET_BATCHES = 50      # batches whose scenes are sorted by size together


def batches(n: int, batch_size: int, rng: np.random.Generator | None, rank: int = 0, world: int = 1,
            sizes: np.ndarray | None = None):
    """Index batches over n scenes: shuffled when rng is given; rank r of world takes every world-th batch.
    ``sizes`` (n,) (agents per scene; with rng): each run of BUCKET_BATCHES shuffled batches is regrouped
    by size, and the batches shuffled again, so that a batch pads few empty slots (real crowds range from
    2 to 80 people)."""
    order = rng.permutation(n) if rng is not None else np.arange(n)
    if sizes is not None and rng is not None:
        span = batch_size * BUCKET_BATCHES
        order = np.concatenate([o[np.argsort(sizes[o], kind="stable")] for o in np.split(order, range(span, n, span))])
    chunks = [order[i:i + batch_size] for i in range(0, n, batch_size)]
    if sizes is not None and rng is not None:
        chunks = [chunks[k] for k in rng.permutation(len(chunks))]
    if world > 1:
        usable = len(chunks) - len(chunks) % world    # every rank the same number of steps
        chunks = chunks[:usable][rank::world]
    return chunks


def counterfactual_batch(scenes: SceneSet, idx: np.ndarray, per_scene: int, rng: np.random.Generator):
    """Up to ``per_scene`` counterfactuals of the ego per scene: (scene row, removed agent) arrays.

    Sampled among the ego's present neighbours (all of them when per_scene <= 0), always including
    one non-causal and one causal neighbour where the scene has them, so that a small sample still
    gives the contrastive loss its positive and its negatives.
    """
    rows: list[int] = []
    agents: list[int] = []
    for r, s in enumerate(idx):
        others = np.flatnonzero(scenes.present[s])
        others = others[others != EGO]
        if 0 < per_scene < len(others):
            assert scenes.effects is not None       # a training set carries its labels (load_scenes)
            eff = scenes.effects[s, EGO, others]
            first = [rng.choice(others[m]) for m in (eff <= NON_CAUSAL_MAX, eff >= CAUSAL_MIN) if m.any()]
            rest = rng.permutation(np.setdiff1d(others, first))[:per_scene - len(first)]
            others = np.concatenate([np.array(first, dtype=np.int64), rest])
        rows.extend([r] * len(others))
        agents.extend(others.tolist())
    return np.array(rows, dtype=np.int64), np.array(agents, dtype=np.int64)


def pack_counterfactuals(n_scenes: int, rows: np.ndarray, embeddings: torch.Tensor, effects: np.ndarray):
    """The counterfactual embeddings (M, p) of ``counterfactual_batch``'s (rows, ...) per scene:
    (n_scenes, K, p) embeddings, (n_scenes, K) effects and validity, K the most any scene has."""
    counts = np.bincount(rows, minlength=n_scenes)
    K = int(counts.max())
    slot = np.concatenate([np.arange(c) for c in counts])
    packed = torch.zeros(n_scenes, K, embeddings.shape[-1])
    packed[rows, slot] = embeddings
    eff = torch.zeros(n_scenes, K)
    eff[rows, slot] = torch.from_numpy(effects.astype(np.float32))
    valid = torch.zeros(n_scenes, K, dtype=torch.bool)
    valid[rows, slot] = True
    return packed, eff, valid
