"""A labelled dataset as forecasting samples: every scene's observed past and future, and the labels.

The data type that training and evaluation share; it lives with the datasets, below both, so that
neither imports the other for it. For the ego (slot 0) it carries the neighbours' causal effects and
the counterfactual scenes without each of them (whose past differs from the factual one under removal
``start`` and equals it minus the removed agent under ``present``).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..constants import OBS_FRAMES
from ..errors import DatasetError
from . import dataset


class PresentRemoval:
    """The counterfactual scenes of a dataset with ``present`` removals and no simulated counterfactual
    futures (a converted bag): ``[s, j]`` is scene s's factual past without agent j, futures NaN. Made
    when indexed, never stored (n x n x 20 x 2 floats a scene). Supports what training and evaluation
    ask of ``SceneSet.cf``: ``cf[s]`` (one scene's N removals), ``cf[scenes]`` (a subset of the scenes,
    as a slice or an index array) and ``cf[scenes, agents, ...]`` (paired integers or index arrays, then
    any further index)."""

    def __init__(self, trajectories: np.ndarray):
        self.trajectories = trajectories                  # (S, N, 20, 2)
        S, N = trajectories.shape[:2]
        self.shape = (S, N, N) + trajectories.shape[2:]

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, key):
        if isinstance(key, (int, np.integer)):                          # one scene: every removal
            n = self.shape[1]
            return self[np.full(n, key), np.arange(n)]
        if not isinstance(key, tuple):                                  # a subset of the scenes
            return PresentRemoval(self.trajectories[key])
        scenes, agents, *rest = key
        scenes, agents = np.asarray(scenes), np.asarray(agents)
        one = scenes.ndim == agents.ndim == 0
        scenes, agents = np.atleast_1d(scenes), np.atleast_1d(agents)
        if scenes.ndim != 1 or agents.shape != scenes.shape:
            raise IndexError("PresentRemoval takes paired scenes and agents (integers or 1-d arrays)")
        out = self.trajectories[scenes].copy()
        out[np.arange(len(scenes)), agents] = np.nan
        out[:, :, OBS_FRAMES:] = np.nan
        out = out[(slice(None), *rest)]
        return out[0] if one else out


@dataclass
class SceneSet:
    """Scenes as arrays (S scenes, N slots)."""
    past: np.ndarray        # (S, N, 8, 2) float32, NaN where absent
    future: np.ndarray      # (S, N, 12, 2)
    present: np.ndarray     # (S, N) bool
    cf: np.ndarray | PresentRemoval | None   # (S, N, N, 20, 2): [s, j] the scene without agent j
    effects: np.ndarray | None   # (S, N, N)
    category: np.ndarray | None  # (S, N, N)
    removal: str | None = None

    def __len__(self) -> int:
        return len(self.present)

    def sizes(self) -> np.ndarray:
        """(S,) slots in use per scene: one after the last slot with any observed or future position."""
        used = np.isfinite(self.past[..., 0]).any(-1) | np.isfinite(self.future[..., 0]).any(-1)
        return np.where(used.any(1), used.shape[1] - np.argmax(used[:, ::-1], 1), 0)

    def trimmed(self) -> SceneSet:
        """The same scenes without the trailing slots that are empty in all of them (padding of a dataset
        whose scenes differ in size)."""
        n = max(int(self.sizes().max(initial=0)), 1)
        if n == self.present.shape[1]:
            return self
        cf = self.cf
        if isinstance(cf, PresentRemoval):
            cf = PresentRemoval(cf.trajectories[:, :n])
        elif cf is not None:
            cf = cf[:, :n, :n]
        pick = lambda a: None if a is None else a[:, :n, :n]  # noqa: E731
        return SceneSet(self.past[:, :n], self.future[:, :n], self.present[:, :n], cf, pick(self.effects),
                        pick(self.category), self.removal)

    def take(self, idx) -> SceneSet:
        """The scenes at idx (labels and counterfactuals included)."""
        pick = lambda a: None if a is None else a[idx]  # noqa: E731
        return SceneSet(self.past[idx], self.future[idx], self.present[idx], pick(self.cf), pick(self.effects),
                        pick(self.category), self.removal)


def load_scenes(path: Path, with_counterfactuals: bool = True, one_per_window: bool = False,
                max_agents: int | None = None) -> SceneSet:
    """A simulated dataset folder (or shard) as a SceneSet; raises DatasetError. ``one_per_window``,
    ``max_agents``: see ``dataset.load``."""
    data = dataset.load(path, one_per_window, max_agents)
    traj = data["trajectories"].astype(np.float32)
    manifest = Path(path) / "manifest.json"
    removal = None
    if manifest.exists():
        try:
            meta = json.loads(manifest.read_text())
        except json.JSONDecodeError as e:
            raise DatasetError(f"{manifest} is not valid JSON ({e})") from None
        removal = meta.get("removal") if isinstance(meta, dict) else None
    cf = data.get("cf_trajectories")
    if cf is None and "effects" in data and removal == "present":
        cf = PresentRemoval(traj)
    return SceneSet(past=traj[:, :, :OBS_FRAMES], future=traj[:, :, OBS_FRAMES:], present=data["present"],
                    cf=cf if with_counterfactuals else None, effects=data.get("effects"),
                    category=data.get("category"), removal=removal)
