"""The learned heading rule's network (sim/headings.py): which way each agent is going, from tracks.

A model whose prior uses the ``learned`` heading rule carries it (Forecaster.heading_net), so its
weights travel in the model file; the prior runs it in numpy (headings.mlp), from :meth:`arrays`.
Trained apart from the forecaster, on the simulator's goals (train/heading.py), and never by the
forecaster's or the effect head's losses: the prior is no part of their gradient.
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ..sim.headings import feature_count

WIDTH = 128


class HeadingNet(nn.Module):
    def __init__(self, steps: int, width: int = WIDTH):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(feature_count(steps), width), nn.ReLU(), nn.Linear(width, width),
                                 nn.ReLU(), nn.Linear(width, 2))
        last = self.net[-1]
        assert isinstance(last, nn.Linear)
        with torch.no_grad():              # starts as the displacement rule: no turn from the x axis
            last.weight.zero_()
            last.bias.zero_()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Unit headings (..., 2) in each agent's frame, for features (..., F) (headings.features)."""
        out = self.net(x) + x.new_tensor([1.0, 0.0])
        return out / out.norm(dim=-1, keepdim=True).clamp(min=1e-6)

    def arrays(self) -> list[np.ndarray]:
        """Its weights for headings.mlp: [W0, b0, W1, b1, W2, b2], float64."""
        return [p.detach().double().numpy().copy() for layer in self.net if isinstance(layer, nn.Linear)
                for p in (layer.weight, layer.bias)]


def with_heading_net(model, net: HeadingNet):
    """A copy of ``model`` (a Forecaster whose head reads a rollout prior) whose prior uses the learned
    heading rule with ``net``; every other weight as it was."""
    from .autobots import Forecaster, ModelConfig
    if not model.cfg.effect_prior:
        raise ValueError("a model whose effect head reads no rollout prior has no use for a heading net")
    learned = Forecaster(ModelConfig.from_dict({**model.cfg.to_dict(), "effect_prior_heading": "learned"}))
    state = {k: v for k, v in model.state_dict().items() if not k.startswith("heading_net.")}
    state.update({f"heading_net.{k}": v for k, v in net.state_dict().items()})
    learned.load_state_dict(state)
    return learned.eval()
