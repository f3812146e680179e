"""Probe: the crowd model's rollout from observed tracks alone as an estimator of present effects.

    .venv/bin/python docs/notebook/probes/orca_prior.py TEST_SET [last|mean] [GOAL_AHEAD_M] [ORCA_STEPS_PER_FRAME]

Each agent at its last position with its last velocity, heading GOAL_AHEAD_M metres (default 10) on
along its last velocity (last) or its observed displacement (mean); present removal rolled out 12
frames with ORCA_STEPS_PER_FRAME steps a frame (default 20, the simulator's); the ego's row scored
against the labels. sim/prior.py is what came of it.
"""
from __future__ import annotations

import sys

import numpy as np

from causal_predict_ros.constants import DIRECT_CAUSAL, EGO, FRAME_DT, INDIRECT_CAUSAL, NON_CAUSAL
from causal_predict_ros.evaluation.metrics import separation
from causal_predict_ros.sim.engine import Crowd
from causal_predict_ros.sim.labels import present_removal
from causal_predict_ros.sim.params import SimParams
from causal_predict_ros.sim.scene_set import load_scenes


def rollout_estimate(past: np.ndarray, present: np.ndarray, mode: str, ahead: float, steps: int) -> np.ndarray:
    """(S, N, N) rollout effects from observed pasts (S, N, 8, 2)."""
    past = past.astype(np.float64)
    present = present & np.isfinite(past[:, :, -1]).all(-1)
    pos = np.nan_to_num(past[:, :, -1])
    vel = np.nan_to_num((past[:, :, -1] - past[:, :, -2]) / FRAME_DT)
    direction = np.nan_to_num(past[:, :, -1] - past[:, :, 0]) if mode == "mean" else vel
    unit = direction / np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-6)
    crowd = Crowd.from_arrays(pos, vel, pos + unit * ahead, present)
    return present_removal(crowd, 12, SimParams(dt=FRAME_DT / steps, steps_per_frame=steps))[3]


def main() -> None:
    scenes = load_scenes(sys.argv[1])
    mode = sys.argv[2] if len(sys.argv) > 2 else "last"
    ahead = float(sys.argv[3]) if len(sys.argv) > 3 else 10.0
    steps = int(sys.argv[4]) if len(sys.argv) > 4 else 20
    est = rollout_estimate(scenes.past, scenes.present, mode, ahead, steps)[:, EGO]
    true, cat = scenes.effects[:, EGO].astype(float), scenes.category[:, EGO]
    m = np.isfinite(true) & np.isfinite(est) & scenes.present
    m[:, EGO] = False
    t, e, c = true[m], est[m], cat[m]
    err = np.abs(e - t)
    auc, spearman = separation(t, e)
    print(f"{mode} {ahead} m {steps} steps: AUC {auc:.3f} Spearman {spearman:.3f}"
          f" ACE-NC {err[c == NON_CAUSAL].mean():.3f}"
          f" ACE-DC/zero {err[c == DIRECT_CAUSAL].mean() / t[c == DIRECT_CAUSAL].mean():.2f}"
          f" ACE-IC/zero {err[c == INDIRECT_CAUSAL].mean() / t[c == INDIRECT_CAUSAL].mean():.2f}")


if __name__ == "__main__":
    main()
