"""The crowd model's own guess at every removal's effect, from observed tracks alone: a prior for the
effect head (model/effect_head.py).

Goals and leaders are not observed (who saw whom is read from the sampled frames), so each agent is
placed at its last observed position with its last observed velocity and heads for a point
headings.GOAL_AHEAD metres on along its heading (a model's ``effect_prior_heading`` rule, sim/headings.py:
by default its observed displacement, first to last observed step, since an agent swerving now still
shows where it was going), and remembers the neighbours it saw in the observed frames of the last 1.6 s
(the simulator's visibility memory; without it the rollout's agents ignored a neighbour they had just
seen that was now out of view). The crowd is then rolled out PRED_FRAMES frames with and without each
agent, by the rule the ground truth uses (labels.present_removal), with coarser ORCA steps than the
simulator's own: the cost falls in proportion and the guess is no worse (AUC 0.912 at 10 steps a frame
against 0.904 at the simulator's 20 on a present test set, docs/notebook/2026-12-15-effect-head.md). A
model sets its own resolution (ModelConfig.effect_prior_steps); the head trained at 10 reads a prior at
5 as well (docs/notebook/2026-12-20-effect-coverage.md). ``rollouts`` 1 for two guesses copies the first
into the second (half the cost; measured there too, and not taken).

A third guess is the mean of two rollouts with the first guess's goal turned TURN_DEG either way: the
goal is not observed, and an effect averaged over nearby goals (the head reads it beside the first
guess) is less a hostage of one chaotic rollout (docs/notebook/2026-12-21-prior-ensemble.md).

A fourth channel is not an effect but the crowd model's guess at the pair's kind: 1 where j is in i's
neighbour set at an observed frame (the simulator's rule on the tracks, visibility.neighbour_sets) or
at a frame of the first guess's rollout, 0 elsewhere. The labels call a causal pair indirect when j
is never i's neighbour; an estimate of such a pair stays well under its truth unless the head can tell
it from the many look-alike non-causal pairs (docs/notebook/2026-12-21-direct-flag.md).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import FRAME_DT, PRED_FRAMES, PRIOR_CHANNELS
from .engine import NEVER, Crowd
from .headings import ahead, goal_heading
from .labels import present_removal
from .params import ORCA_DT, SimParams
from .visibility import memory_frames, neighbour_sets, seen

STEPS_PER_FRAME = 10     # ORCA steps per 0.4 s frame by default (the simulator takes 20)
TURN_DEG = 10.0          # the third guess's goals: the first's, turned this far either way
EFFECT_GUESSES = PRIOR_CHANNELS - 1   # channels that are rollout effects; the last says who looks direct


def params(steps_per_frame: int = STEPS_PER_FRAME, max_neighbors: int = SimParams.max_neighbors) -> SimParams:
    """The simulator's parameters at a coarser ORCA step; the visibility memory, counted in steps, is kept
    at the simulator's 1.6 s (taken as 80 of the rollout's steps it was 3.2 s at 10 a frame)."""
    dt = FRAME_DT / steps_per_frame
    window = max(1, round(SimParams.visibility_window * ORCA_DT / dt))
    return SimParams(dt=dt, steps_per_frame=steps_per_frame, max_neighbors=max_neighbors, visibility_window=window)


def last_sightings(history: np.ndarray, p: SimParams) -> np.ndarray:
    """(B, N, N) int64 [b, i, j]: the rollout step (0 at the present, negative before) at which i last saw
    j in the observed frames still within the visibility memory; NEVER where it did not."""
    T = history.shape[2]
    frames = min(T, memory_frames(p))
    # Those frames and the one before them, for their velocities (which way each agent looked).
    sighted = seen(history[:, :, max(0, T - frames - 1):], p)[:, :, -frames:]       # (B, i, t, j)
    lag = frames - 1 - np.arange(frames)                             # frames before the present
    steps = np.where(sighted, -lag[:, None] * p.steps_per_frame, NEVER)
    return steps.max(axis=2)


def _turned(direction: np.ndarray, degrees: float) -> np.ndarray:
    c, s = np.cos(np.deg2rad(degrees)), np.sin(np.deg2rad(degrees))
    return direction @ np.array([[c, s], [-s, c]])        # a row vector turned anticlockwise


def prior_effects(history: np.ndarray, guesses: int = 1, steps_per_frame: int = STEPS_PER_FRAME,
                  max_neighbors: int = SimParams.max_neighbors, rollouts: int | None = None,
                  heading_rule: str = "displacement", heading_weights: list[np.ndarray] | None = None) -> np.ndarray:
    """(B, N, N, guesses) float32 [b, i, j, g]: the rollout's effect of removing j on i, for histories
    (B, N, T, 2) (NaN where unobserved); guess 0 heads for a goal along each agent's heading (by
    ``heading_rule``, with ``heading_weights`` for the learned one: headings.goal_heading), guess 1
    (with ``guesses`` 2 or more) along the last velocity, guess 2 (with 3 or more) is the mean of
    two rollouts along the heading turned TURN_DEG either way; channel 3 (with 4) is 1
    where j looks direct for i (the module's docstring), 0 elsewhere. 0 on the diagonal and wherever i
    or j has no last observation. ``steps_per_frame`` and ``max_neighbors``: the rollout's ORCA
    resolution and neighbour count; ``rollouts``: how many of the effect guesses are rolled out (1 to
    ``min(guesses, 3)``, default all), the rest copying the last one rolled out."""
    if not 1 <= guesses <= PRIOR_CHANNELS:
        raise ValueError(f"guesses must be 1 to {PRIOR_CHANNELS}, not {guesses!r}")
    effect_guesses = min(guesses, EFFECT_GUESSES)
    run = effect_guesses if rollouts is None else rollouts
    if not 1 <= run <= effect_guesses:
        raise ValueError(f"rollouts must be 1 to guesses ({effect_guesses}), not {rollouts!r}")
    h = np.asarray(history, np.float64)
    B, N = h.shape[:2]
    valid = np.all(np.isfinite(h), axis=-1)                          # (B, N, T)
    present = valid[:, :, -1]
    if not present.any():
        return np.zeros((B, N, N, guesses), np.float32)
    pos = np.nan_to_num(h[:, :, -1])
    both = valid[:, :, -1] & valid[:, :, -2]
    vel = np.where(both[..., None], np.nan_to_num(h[:, :, -1] - h[:, :, -2]) / FRAME_DT, 0.0)
    heading = goal_heading(h, heading_rule, heading_weights)
    # Each guess's goals, one rollout each; a guess is the mean of its rollouts.
    per_guess = [[heading], [vel], [_turned(heading, TURN_DEG), _turned(heading, -TURN_DEG)]][:run]
    goals = [ahead(pos, d) for directions in per_guess for d in directions]
    k = len(goals)
    p = params(steps_per_frame, max_neighbors)
    # Every rollout in one batch of scenes: one call.
    crowd = Crowd.from_arrays(np.tile(pos, (k, 1, 1)), np.tile(vel, (k, 1, 1)),
                              np.concatenate(goals), np.tile(present, (k, 1)))
    crowd.last_seen[:] = np.tile(last_sightings(h, p), (k, 1, 1))
    _, neighbours, _, effects = present_removal(crowd, PRED_FRAMES, p)
    effects = np.nan_to_num(effects).reshape(k, B, N, N)                         # (k, B, N, N)
    parts = np.split(effects, np.cumsum([len(d) for d in per_guess])[:-1])    # each guess's rollouts
    out = np.stack([part.mean(0) for part in parts], -1).astype(np.float32)
    out = out[..., np.minimum(np.arange(effect_guesses), run - 1)]
    if guesses <= EFFECT_GUESSES:
        return out
    direct = looks_direct(h, max_neighbors, rollout=neighbours[:B].any(-2))    # guess 0's: the first B
    return np.concatenate([out, direct[..., None]], -1)


def looks_direct(history: np.ndarray, max_neighbors: int = SimParams.max_neighbors,
                 rollout: np.ndarray | None = None) -> np.ndarray:
    """(..., N, N) float32: the fourth prior channel for histories (..., N, T, 2): 1 where j is in i's
    neighbour set at an observed frame (the tracks' rule) or, given ``rollout`` (..., N, N) bool, at a
    frame of a rollout; 0 elsewhere, on the diagonal and wherever i or j is not observed now."""
    h = np.asarray(history, np.float64)
    N = h.shape[-3]
    direct = neighbour_sets(h, p=SimParams(max_neighbors=max_neighbors)).any(-2)
    if rollout is not None:
        direct = direct | rollout
    present = np.all(np.isfinite(h[..., -1, :]), axis=-1)
    pair = present[..., :, None] & present[..., None, :] & ~np.eye(N, dtype=bool)
    return (direct & pair).astype(np.float32)


@dataclass(frozen=True)
class PriorSettings:
    """The rollout prior one model's effect head reads (its ModelConfig: ``effect_prior`` guesses at
    ``effect_prior_steps`` ORCA steps a frame, agents heading by ``effect_prior_heading``, the learned
    rule's network as numpy arrays), in one value that the predictor, the training loop and the node's
    prior process (pickled) all compute it from."""
    guesses: int
    steps_per_frame: int
    heading_rule: str
    heading_weights: list[np.ndarray] | None      # None but for the learned rule

    def effects(self, history: np.ndarray) -> np.ndarray:
        """prior_effects (B, N, N, guesses) of histories (B, N, T, 2)."""
        return prior_effects(history, self.guesses, self.steps_per_frame, heading_rule=self.heading_rule,
                             heading_weights=self.heading_weights)
