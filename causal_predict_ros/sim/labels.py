"""Counterfactual causal labels: re-simulate each scene once per removed agent.

Removal ``start`` (the paper's): the agent is deleted from the initial state and the whole scene is
re-simulated, so the past can change too. Removal ``present``: the agent is deleted at the last
observed frame and only the future is re-simulated ("what changes if this person is gone from now on").

Every variant batch steps together with the factual scenes, and since every agent's trajectory is
known in every variant, the labels are full matrices: ``effects[s, i, j]`` is the effect of removing j
on agent i (REFERENCE.md: mean over the 12 predicted frames of the distance between factual and
counterfactual positions), for every agent i as ego.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .engine import Crowd, rollout
from .params import (AMBIGUOUS, CAUSAL_MIN, DIRECT_CAUSAL, INDIRECT_CAUSAL, N_FRAMES, NON_CAUSAL,
                     NON_CAUSAL_MAX, NO_LABEL, OBS_FRAMES, SimParams)

REMOVALS = ("start", "present")


@dataclass
class Labels:
    trajectories: np.ndarray     # (S, N, F, 2) factual, frames 1..F
    neighbors: np.ndarray        # (S, N, F, N) bool, factual neighbour sets
    cf_trajectories: np.ndarray  # (S, N, N, F, 2): [s, j] is the scene with agent j removed (NaN rows for j)
    effects: np.ndarray          # (S, N, N): effect of j on i; NaN on the diagonal and for empty slots
    direct: np.ndarray           # (S, N, N) bool: j in i's neighbour set at some frame
    category: np.ndarray         # (S, N, N) uint8, see params


def categorise(effects: np.ndarray, direct: np.ndarray) -> np.ndarray:
    """Category codes of REFERENCE.md's label rules; NO_LABEL where the effect is NaN."""
    cat = np.full(effects.shape, AMBIGUOUS, np.uint8)
    cat[np.isnan(effects)] = NO_LABEL
    cat[effects <= NON_CAUSAL_MAX] = NON_CAUSAL
    causal = effects >= CAUSAL_MIN
    cat[causal & direct] = DIRECT_CAUSAL
    cat[causal & ~direct] = INDIRECT_CAUSAL
    return cat


def label(crowd: Crowd, p: SimParams, removal: str = "start", n_frames: int = N_FRAMES,
          obs_frames: int = OBS_FRAMES, factual: tuple[np.ndarray, np.ndarray] | None = None) -> Labels:
    """Simulate the factual scenes and every single-agent removal; return the full label matrices.

    ``crowd`` is the initial state (left unchanged). ``factual`` may pass an already simulated
    (trajectories, neighbours) pair of the same crowd, so filters can run before labelling; removal
    ``present`` re-runs the factual scene anyway, since it needs the state at the last observed frame.
    """
    if removal not in REMOVALS:
        raise ValueError(f"removal must be one of {REMOVALS}, not {removal!r}")
    S, N = crowd.shape
    scene, removed = np.nonzero(crowd.present)          # one variant per present agent
    if removal == "start":
        if factual is None:
            factual = rollout(crowd.copy(), n_frames, p)
        traj, nbrs = factual
        variants = crowd.take(scene)
        variants.remove(removed)
        cf_traj, _ = rollout(variants, n_frames, p, record_neighbours=False)
    else:
        state = crowd.copy()
        past, past_nbrs = rollout(state, obs_frames, p)
        at_present = state.copy()
        future, future_nbrs = rollout(state, n_frames - obs_frames, p)
        traj = np.concatenate([past, future], axis=2)
        nbrs = np.concatenate([past_nbrs, future_nbrs], axis=2)
        variants = at_present.take(scene)
        variants.remove(removed)
        cf_future, _ = rollout(variants, n_frames - obs_frames, p, record_neighbours=False)
        cf_past = past[scene].copy()
        cf_past[np.arange(scene.size), removed] = np.nan
        cf_traj = np.concatenate([cf_past, cf_future], axis=2)

    cf = np.full((S, N, N, n_frames, 2), np.nan)
    cf[scene, removed] = cf_traj
    gap = np.linalg.norm(cf[:, :, :, obs_frames:] - traj[:, None, :, obs_frames:], axis=-1).mean(-1)
    effects = np.swapaxes(gap, 1, 2)                 # [s, j, i] -> [s, i, j]: effect of j on i
    eye = np.eye(N, dtype=bool)
    effects[:, eye] = np.nan
    direct = nbrs.any(axis=2)
    return Labels(trajectories=traj, neighbors=nbrs, cf_trajectories=cf, effects=effects,
                  direct=direct, category=categorise(effects, direct))
