"""Probe: does the rollout estimate add to a learned head? A small MLP on [head, rollout x 2] (log).

    .venv/bin/python docs/notebook/probes/prior_with_head.py HEAD_MODEL TRAIN_SET TEST_SET

HEAD_MODEL: run B of docs/notebook/2026-12-15-effect-head.md, whose head predates the indirect-path
update (run it with the code of commit c5166b1: PYTHONPATH=a checkout of it). The MLP is fitted on
the first 2,000 scenes of TRAIN_SET and scored on TEST_SET's ego rows.
"""
from __future__ import annotations

import sys

import numpy as np
import torch
from orca_prior import rollout_estimate

from causal_predict_ros import Predictor
from causal_predict_ros.constants import DIRECT_CAUSAL, EGO, INDIRECT_CAUSAL, NON_CAUSAL
from causal_predict_ros.evaluation.metrics import separation
from causal_predict_ros.sim.scene_set import load_scenes


def features(predictor, path, n=None):
    scenes = load_scenes(path)
    if n:
        scenes = scenes.take(np.arange(min(n, len(scenes))))
    head = np.concatenate([predictor.effect_rows(scenes.past[i:i + 64], EGO) for i in range(0, len(scenes), 64)])
    last = rollout_estimate(scenes.past, scenes.present, "last", 10.0, 20)[:, EGO]
    mean = rollout_estimate(scenes.past, scenes.present, "mean", 10.0, 20)[:, EGO]
    true = scenes.effects[:, EGO].astype(float)
    m = np.isfinite(true) & scenes.present & np.isfinite(head)
    m[:, EGO] = False
    x = np.log(np.stack([head[m], last[m], mean[m]], -1) + 0.02).astype(np.float32)
    return x, true[m], scenes.category[:, EGO][m]


def report(name, est, true, cat):
    err = np.abs(est - true)
    auc, spearman = separation(true, est)
    print(f"{name}: AUC {auc:.3f} Spearman {spearman:.3f} ACE-NC {err[cat == NON_CAUSAL].mean():.3f} "
          f"ACE-DC/zero {err[cat == DIRECT_CAUSAL].mean() / true[cat == DIRECT_CAUSAL].mean():.2f} "
          f"ACE-IC/zero {err[cat == INDIRECT_CAUSAL].mean() / true[cat == INDIRECT_CAUSAL].mean():.2f}", flush=True)


def main() -> None:
    torch.set_num_threads(1)
    predictor = Predictor.load(sys.argv[1])
    x_train, y_train, _ = features(predictor, sys.argv[2], 2000)
    x_test, y_test, c_test = features(predictor, sys.argv[3])
    report("head", np.exp(x_test[:, 0]) - 0.02, y_test, c_test)
    for cols, name in (([0], "head refit"), ([1, 2], "rollout, both goals"), ([0, 1, 2], "head + rollout")):
        torch.manual_seed(0)
        net = torch.nn.Sequential(torch.nn.Linear(len(cols), 64), torch.nn.GELU(), torch.nn.Linear(64, 64),
                                  torch.nn.GELU(), torch.nn.Linear(64, 1), torch.nn.Softplus())
        opt = torch.optim.Adam(net.parameters(), 1e-3)
        xs, ys = torch.from_numpy(x_train[:, cols]), torch.from_numpy(y_train.astype(np.float32))
        rng = np.random.default_rng(0)
        for _ in range(30):
            for b in np.array_split(rng.permutation(len(xs)), len(xs) // 256):
                loss = (net(xs[b])[:, 0] - ys[b]).abs().mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
        report(name, net(torch.from_numpy(x_test[:, cols])).detach().numpy()[:, 0], y_test, c_test)


if __name__ == "__main__":
    main()
