"""The cost of one training step of the forecaster by crowd size: forward and backward of the prediction
loss, batch 16, train mode, one thread, the ETH-UCY config's model (social radius 5 m, 2 m).

    .venv/bin/python docs/notebook/probes/step_cost.py

Prints, per agents per scene, the seconds of the third of three steps (the first two warm up).
"""
from __future__ import annotations

import time

import torch

from causal_predict_ros.model.autobots import Forecaster, ModelConfig
from causal_predict_ros.train import losses


def main() -> None:
    torch.set_num_threads(1)
    torch.manual_seed(0)
    model = Forecaster(ModelConfig(social_radius=(5.0, 2.0))).train()
    for n in (8, 16, 32, 64):
        past = torch.randn(16, n, 8, 2).cumsum(2)
        valid = torch.ones(16, n, 8, dtype=torch.bool)
        future, target = torch.randn(16, n, 12, 2), torch.ones(16, n, dtype=torch.bool)
        for _ in range(3):
            t0 = time.perf_counter()
            out = model(past, valid)
            t1 = time.perf_counter()
            loss, _ = losses.prediction_loss(out, future, target, 100.0)
            loss.backward()
            t2 = time.perf_counter()
        print(f"{n} agents: forward {t1 - t0:.3f} s, backward {t2 - t1:.3f} s")


if __name__ == "__main__":
    main()
