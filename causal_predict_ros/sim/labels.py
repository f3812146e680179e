"""Counterfactual causal labels: re-simulate each scene once per removed agent.

Removal ``start`` (the paper's): the agent is deleted from the initial state and the whole scene is
re-simulated, so the past can change too. Removal ``present``: the agent is deleted at the last
observed frame and only the future is re-simulated ("what changes if this person is gone from now on").

Every variant batch steps together with the factual scenes, and since every agent's trajectory is
known in every variant, the labels are full matrices: ``effects[s, i, j]`` is the effect of removing j
on agent i (docs/reference.md, "Counterfactual labels": mean over the 12 predicted frames of the
distance between factual and counterfactual positions), for every agent i as ego.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import (
    AMBIGUOUS,
    CAUSAL_MIN,
    DIRECT_CAUSAL,
    INDIRECT_CAUSAL,
    N_FRAMES,
    NO_LABEL,
    NON_CAUSAL,
    NON_CAUSAL_MAX,
    OBS_FRAMES,
)
from .engine import Crowd, rollout
from .params import SimParams

REMOVALS = ("start", "present")


@dataclass
class Labels:
    trajectories: np.ndarray     # (S, N, F, 2) factual, frames 1..F
    neighbors: np.ndarray        # (S, N, F, N) bool, factual neighbour sets
    cf_trajectories: np.ndarray  # (S, N, N, F, 2): [s, j] is the scene with agent j removed (NaN rows for j)
    effects: np.ndarray          # (S, N, N): effect of j on i; NaN on the diagonal and for empty slots
    direct: np.ndarray           # (S, N, N) bool: j in i's neighbour set at some frame
    category: np.ndarray         # (S, N, N) uint8, codes in constants.py


def categorise(effects: np.ndarray, direct: np.ndarray) -> np.ndarray:
    """Category codes of the label rule (docs/reference.md, "Counterfactual labels"); NO_LABEL where the
    effect is NaN."""
    cat = np.full(effects.shape, AMBIGUOUS, np.uint8)
    cat[np.isnan(effects)] = NO_LABEL
    cat[effects <= NON_CAUSAL_MAX] = NON_CAUSAL
    causal = effects >= CAUSAL_MIN
    cat[causal & direct] = DIRECT_CAUSAL
    cat[causal & ~direct] = INDIRECT_CAUSAL
    return cat


def effect_matrix(factual: np.ndarray, cf: np.ndarray) -> np.ndarray:
    """(S, N, N) [s, i, j]: the effect of removing j on i, the mean over the given frames of the distance
    between i's factual positions (factual (S, N, F, 2)) and its positions without j (cf (S, N, N, F, 2),
    [s, j] the scene without j); NaN on the diagonal and for empty slots."""
    gap = np.linalg.norm(cf - factual[:, None], axis=-1).mean(-1)
    effects = np.swapaxes(gap, 1, 2)                 # [s, j, i] -> [s, i, j]
    effects[:, np.eye(gap.shape[1], dtype=bool)] = np.nan
    return effects


def _without_each(crowd: Crowd, n_frames: int, p: SimParams) -> np.ndarray:
    """(S, N, N, F, 2): [s, j] scene s run n_frames on from ``crowd`` (unchanged) without agent j; NaN
    where j is an empty slot. Every variant steps in one batch."""
    S, N = crowd.shape
    scene, removed = np.nonzero(crowd.present)
    variants = crowd.take(scene)
    variants.remove(removed)
    cf = np.full((S, N, N, n_frames, 2), np.nan)
    cf[scene, removed] = rollout(variants, n_frames, p, record_neighbours=False)[0]
    return cf


def present_removal(state: Crowd, n_frames: int, p: SimParams):
    """Removal ``present`` from ``state``: the factual run n_frames on (``state`` advances along it) and one
    run per present agent without that agent from now on. Returns the factual trajectories (S, N, F, 2)
    and neighbour sets (S, N, F, N), the counterfactual trajectories (S, N, N, F, 2) and the effects
    (S, N, N) over those frames. The dataset labels and the simulator node's ground truth both use it."""
    cf = _without_each(state, n_frames, p)
    traj, nbrs = rollout(state, n_frames, p)
    return traj, nbrs, cf, effect_matrix(traj, cf)


def label(crowd: Crowd, p: SimParams, removal: str = "start", n_frames: int = N_FRAMES,
          obs_frames: int = OBS_FRAMES, factual: tuple[np.ndarray, np.ndarray] | None = None) -> Labels:
    """Simulate the factual scenes and every single-agent removal; return the full label matrices.

    ``crowd`` is the initial state (left unchanged). ``factual`` may pass an already simulated
    (trajectories, neighbours) pair of the same crowd, so filters can run before labelling; removal
    ``present`` re-runs the factual scene anyway, since it needs the state at the last observed frame.
    """
    if removal not in REMOVALS:
        raise ValueError(f"removal must be one of {REMOVALS}, not {removal!r}")
    if removal == "start":
        traj, nbrs = rollout(crowd.copy(), n_frames, p) if factual is None else factual
        cf = _without_each(crowd, n_frames, p)
        effects = effect_matrix(traj[:, :, obs_frames:], cf[:, :, :, obs_frames:])
    else:
        state = crowd.copy()
        past, past_nbrs = rollout(state, obs_frames, p)
        future, future_nbrs, cf_future, effects = present_removal(state, n_frames - obs_frames, p)
        traj = np.concatenate([past, future], axis=2)
        nbrs = np.concatenate([past_nbrs, future_nbrs], axis=2)
        # Removed at the present, j leaves the past as it was, less j's own track.
        kept = crowd.present[:, :, None] & ~np.eye(crowd.shape[1], dtype=bool)       # [s, j, i]
        cf_past = np.where(kept[..., None, None], past[:, None], np.nan)
        cf = np.concatenate([cf_past, cf_future], axis=3)
    direct = np.any(nbrs, axis=2)      # ndarray.any's stub says it may be a scalar; np.any's does not
    return Labels(trajectories=traj, neighbors=nbrs, cf_trajectories=cf, effects=effects,
                  direct=direct, category=categorise(effects, direct))
