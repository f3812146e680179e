"""Probe: the rollout prior with the simulator's followers inferred from the tracks (not taken).

    .venv/bin/python docs/notebook/probes/prior_leaders.py validate
    NUMBA_NUM_THREADS=1 .venv/bin/python docs/notebook/probes/prior_leaders.py alone OPEN
    NUMBA_NUM_THREADS=1 .venv/bin/python docs/notebook/probes/prior_leaders.py head OPEN DENSITY [MODEL]
    NUMBA_NUM_THREADS=1 .venv/bin/python docs/notebook/probes/prior_leaders.py train [causal-predict train's arguments]

A follower in the simulator heads for its leader's current position; from tracks, an agent whose
velocity points at a near agent walking the same way, over the last 1.6 s, is taken to follow it
(``infer_leaders``). ``validate`` checks that against the simulator's own leaders; ``alone`` scores
guess 1 of the prior with and without the inferred followers (ego rows); ``head`` scores MODEL's head
reading the prior with them (tools/effect_targets.py); ``train`` runs ``causal-predict train`` with the
prior with them in training and validation.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from causal_predict_ros.constants import FRAME_DT, PRED_FRAMES
from causal_predict_ros.sim import prior as sim_prior
from causal_predict_ros.sim import scenarios
from causal_predict_ros.sim.engine import Crowd, rollout
from causal_predict_ros.sim.labels import present_removal
from causal_predict_ros.sim.params import SimParams
from causal_predict_ros.sim.scene_set import load_scenes

sys.path.insert(0, str(Path(__file__).resolve().parent))
from prior_memory import rollout_start, score_alone  # noqa: E402  (a probe beside this one)

FRAMES, POINTING, SAME_WAY, NEAR, MOVING = 4, 0.98, 0.8, 2.5, 0.2


def infer_leaders(history: np.ndarray) -> np.ndarray:
    """(B, N): the agent each one follows (-1: none), for histories (B, N, T, 2)."""
    B, N, T, _ = history.shape
    recent = history[:, :, max(0, T - FRAMES - 1):]
    vel = (recent[:, :, 1:] - recent[:, :, :-1]) / FRAME_DT
    seen = np.isfinite(vel).all(-1).all(-1)
    vel, pos = np.nan_to_num(vel), np.nan_to_num(recent[:, :, 1:])
    to_other = pos[:, None] - pos[:, :, None]                                 # [b, i, j, t] = p_j - p_i
    dist = np.linalg.norm(to_other, axis=-1)
    speed = np.linalg.norm(vel, axis=-1)
    pointing = np.einsum("bijtx,bitx->bijt", to_other, vel) / np.maximum(dist * speed[:, :, None], 1e-9)
    same_way = np.einsum("bitx,bjtx->bijt", vel, vel) / np.maximum(speed[:, :, None] * speed[:, None], 1e-9)
    candidate = (seen[:, :, None] & seen[:, None, :] & (speed.min(-1) > MOVING)[:, :, None]
                 & (pointing.mean(-1) >= POINTING) & (same_way.mean(-1) >= SAME_WAY) & (dist.max(-1) <= NEAR))
    candidate[:, np.arange(N), np.arange(N)] = False
    nearest = np.where(candidate, dist[..., -1], np.inf).argmin(-1)
    return np.where(candidate.any(-1), nearest, -1)


def prior_with_leaders(history: np.ndarray, guesses: int = 2, steps_per_frame: int = 5,
                       heading_rule: str = "displacement", heading_weights=None) -> np.ndarray:
    """sim/prior.py's prior_effects (at 711b9f2) with the inferred followers following (the displacement
    heading rule only, as then)."""
    if heading_rule != "displacement":
        raise SystemExit(f"prior_leaders.py models the displacement heading rule, not {heading_rule!r}")
    h = np.asarray(history, np.float64)
    present, pos, vel, heading = rollout_start(h)
    leader = infer_leaders(h)
    p = sim_prior.params(steps_per_frame)
    out = []
    for direction in (heading, vel)[:guesses]:
        crowd = Crowd.from_arrays(pos, vel, sim_prior.ahead(pos, direction), present, leader)
        crowd.last_seen[:] = sim_prior.last_sightings(h, p)
        out.append(np.nan_to_num(present_removal(crowd, PRED_FRAMES, p)[3]))
    return np.stack(out, -1).astype(np.float32)


def validate(scenes: int = 300, seed: int = 5) -> None:
    pos, vel, goal, present, leader = scenarios.sample_batch("open_area", scenes, np.random.default_rng(seed))
    traj, _ = rollout(Crowd.from_arrays(pos, vel, goal, present, leader), 8, SimParams())
    found, true = infer_leaders(traj), np.where(present, leader, -1)
    right = ((found >= 0) & (found == true)).sum()
    print(f"{int((true >= 0).sum())} followers of {int(present.sum())} agents; {int((found >= 0).sum())} found, "
          f"{right} right: precision {right / (found >= 0).sum():.2f}, recall {right / (true >= 0).sum():.2f}")


def alone(path: str) -> None:
    scenes = load_scenes(path)
    h = scenes.past.astype(np.float64)
    score_alone("memory, 5 steps", sim_prior.prior_effects(h, 1, 5)[..., 0], scenes)
    score_alone("memory and followers, 5 steps", prior_with_leaders(h, 1, 5)[..., 0], scenes)


def _patch() -> None:
    import causal_predict_ros.model.predictor as predictor_module
    import causal_predict_ros.train.loop as loop
    predictor_module.prior_effects = loop.prior_effects = prior_with_leaders


def head(open_area: str, density: str, model: str = "synthetic_effect_head") -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tools"))
    from effect_targets import score

    from causal_predict_ros.model.predictor import Predictor
    _patch()
    predictor = Predictor.load(model, threads=1)
    for label, data in (("open area", open_area), ("density", density)):
        m = score(predictor, Path(data))
        print(f"{model} head, prior with followers, {label}: ADE {m['ade']:.3f} ACE-NC {m['ace_nc']:.4f} "
              f"AUC {m['auc']:.3f} Spearman {m['spearman']:.3f} DC/zero {m['dc_vs_zero']:.3f} "
              f"IC/zero {m['ic_vs_zero']:.3f}", flush=True)


def train(*argv: str) -> None:
    from causal_predict_ros.cli.main import main
    _patch()
    sys.exit(main(["train", *argv]))


if __name__ == "__main__":
    {"validate": validate, "alone": alone, "head": head, "train": train}[sys.argv[1]](*sys.argv[2:])
