"""Probe: the shipped effect head widened, starting as it was, for a fine-tune that tests whether width limits it.

    .venv/bin/python docs/notebook/probes/widen_head.py synthetic_effect_head 256 --out WIDE.pt

The head (model/effect_head.py) is Linear -> GELU -> [path update] -> Linear -> GELU -> Linear. Each new
unit of the first hidden layer gets random input weights (as a fresh layer's), and zero weights out of it
(into the second layer and the path update); each new unit of the second layer random input weights and a
zero weight into the output. So the widened head computes exactly what the old one did, and training
reaches the new units through their zero outgoing weights. The printout checks that the effects agree.
"""
from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
import torch

from causal_predict_ros.model import checkpoint
from causal_predict_ros.model.autobots import Forecaster
from causal_predict_ros.model.predictor import Predictor


def widened(state: dict, fresh: dict, old: int) -> dict:
    """The head's state (prefix effect_head.) grown into ``fresh``'s wider shapes: old units keep their
    weights, new units keep fresh's random input weights, weights out of new units are zero."""
    out = dict(fresh)
    for name, value in state.items():
        if not name.startswith("effect_head."):
            out[name] = value
            continue
        new = fresh[name].clone()
        if name.endswith(("net.0.weight", "net.0.bias", "net.2.bias", "from_path.weight", "from_path.bias")):
            new[:old] = value                                 # rows: old units as they were
        elif name.endswith("net.2.weight"):
            new[:old, :old] = value
            new[:, old:] = 0.0                                # out of the first layer's new units
        elif name.endswith(("to_path.weight", "net.4.weight")):
            new[:, :old] = value
            new[:, old:] = 0.0
        else:
            new = value                                       # widths that do not change
        out[name] = new
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("width", type=int)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    predictor = Predictor.load(args.model)
    model, meta = predictor.model, predictor.metadata
    old = model.cfg.effect_head
    torch.manual_seed(0)
    wide = Forecaster(replace(model.cfg, effect_head=args.width))
    wide.load_state_dict(widened(model.state_dict(), wide.state_dict(), old))
    rng = np.random.default_rng(0)
    h = rng.uniform(-5, 5, (12, 1, 2)) + rng.normal(0, 0.4, (12, 1, 2)) * np.arange(8)[None, :, None]
    a = predictor.predict(h).effects
    b = Predictor(wide.eval()).predict(h).effects
    print(f"width {old} -> {args.width}: largest effect difference {np.nanmax(np.abs(a - b)):.2e} m")
    checkpoint.save(args.out, wide, {**meta, "widened_from": args.model, "widened_to": args.width})


if __name__ == "__main__":
    main()
