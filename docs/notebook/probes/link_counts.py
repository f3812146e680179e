"""How many causal links (effects >= 0.1 m, what the predictor node draws) each model's head gives.

    .venv/bin/python docs/notebook/probes/link_counts.py DATASET MODEL...

For each model: the mean count per scene of pairs with an estimated effect >= CAUSAL_MIN over every
agent's row of each scene's observed history, and of pairs whose true present effect is that large.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from causal_predict_ros.constants import CAUSAL_MIN
from causal_predict_ros.model.predictor import Predictor
from causal_predict_ros.sim.scene_set import load_scenes


def main(data: str, models: list[str]) -> None:
    scenes = load_scenes(Path(data))
    assert scenes.effects is not None
    true = np.mean((scenes.effects >= CAUSAL_MIN).sum((1, 2)))
    print(f"{data}: {len(scenes)} scenes, true links per scene {true:.1f}")
    for name in models:
        predictor = Predictor.load(name, threads=1)
        counts = [int((np.nan_to_num(predictor.predict(past).effects) >= CAUSAL_MIN).sum()) for past in scenes.past]
        print(f"{name}: estimated links per scene {np.mean(counts):.1f}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
