"""Training and evaluation samples from the simulator's labelled datasets.

A sample is one scene: every agent's observed past and future, plus, for the ego (slot 0), its
neighbours' causal effects and the counterfactual scenes without each of them (whose past differs from
the factual one under removal ``start`` and equals it minus the removed agent under ``present``).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..sim import dataset as simdata
from ..sim.params import OBS_FRAMES

EGO = 0


@dataclass
class SceneSet:
    """Scenes as arrays (S scenes, N slots)."""
    past: np.ndarray        # (S, N, 8, 2) float32, NaN where absent
    future: np.ndarray      # (S, N, 12, 2)
    present: np.ndarray     # (S, N) bool
    cf: np.ndarray | None   # (S, N, N, 20, 2): [s, j] the scene without agent j
    effects: np.ndarray | None   # (S, N, N)
    category: np.ndarray | None  # (S, N, N)
    removal: str | None = None

    def __len__(self) -> int:
        return len(self.present)

    def take(self, idx) -> "SceneSet":
        """The scenes at idx (labels and counterfactuals included)."""
        pick = lambda a: None if a is None else a[idx]  # noqa: E731
        return SceneSet(self.past[idx], self.future[idx], self.present[idx], pick(self.cf), pick(self.effects),
                        pick(self.category), self.removal)


def load_scenes(path: Path, with_counterfactuals: bool = True) -> SceneSet:
    """A simulated dataset folder (or shard) as a SceneSet; raises DatasetError."""
    data = simdata.load(path)
    traj = data["trajectories"].astype(np.float32)
    manifest = Path(path) / "manifest.json"
    removal = None
    if manifest.exists():
        import json
        removal = json.loads(manifest.read_text()).get("removal")
    return SceneSet(past=traj[:, :, :OBS_FRAMES], future=traj[:, :, OBS_FRAMES:], present=data["present"],
                    cf=data["cf_trajectories"] if with_counterfactuals else None, effects=data["effects"],
                    category=data["category"], removal=removal)


def to_tensors(past: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    """Histories with NaN for missing as (positions with zeros, validity mask)."""
    valid = np.isfinite(past).all(-1)
    return torch.from_numpy(np.nan_to_num(past)), torch.from_numpy(valid)


def batches(n: int, batch_size: int, rng: np.random.Generator | None, rank: int = 0, world: int = 1):
    """Index batches over n scenes: shuffled when rng is given; rank r of world takes every world-th batch."""
    order = rng.permutation(n) if rng is not None else np.arange(n)
    chunks = [order[i:i + batch_size] for i in range(0, n, batch_size)]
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
    from ..sim.params import CAUSAL_MIN, NON_CAUSAL_MAX
    rows, agents = [], []
    for r, s in enumerate(idx):
        others = np.flatnonzero(scenes.present[s])
        others = others[others != EGO]
        if 0 < per_scene < len(others):
            eff = scenes.effects[s, EGO, others]
            first = [rng.choice(others[m]) for m in (eff <= NON_CAUSAL_MAX, eff >= CAUSAL_MIN) if m.any()]
            rest = rng.permutation(np.setdiff1d(others, first))[:per_scene - len(first)]
            others = np.concatenate([np.array(first, dtype=np.int64), rest])
        rows.extend([r] * len(others))
        agents.extend(others.tolist())
    return np.array(rows, dtype=np.int64), np.array(agents, dtype=np.int64)
