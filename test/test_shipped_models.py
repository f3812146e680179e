"""The models in models/ load by name and meet the Predictor API of docs/interfaces.md; the folder stays small."""
from pathlib import Path

import numpy as np
import pytest

from causal_predict_ros import Predictor

MODELS = Path(__file__).resolve().parents[1] / "models"


# Every model in models/, read from the folder: a model added there is covered without editing this.
SHIPPED = sorted(p.stem for p in MODELS.glob("*.pt"))


def test_the_predictor_nodes_default_model_is_shipped():
    pytest.importorskip("rclpy")            # importing the node module needs rclpy importable, not initialised
    from causal_predict_ros.nodes.predictor_node import DEFAULT_MODEL
    assert DEFAULT_MODEL in SHIPPED, f"predictor_node's default model {DEFAULT_MODEL!r} is not in {MODELS}"


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_model_loads_by_name_and_predicts(name):
    from causal_predict_ros.model.predictor import resolve_model
    from causal_predict_ros.train.config import METHODS
    assert (MODELS / f"{name}.md").exists(), "a shipped model comes with its model card"
    assert resolve_model(name) == MODELS / f"{name}.pt"
    p = Predictor.load(name)
    assert p.metadata["method"] in METHODS
    t = np.arange(8)[:, None] * 0.4
    history = np.stack([np.hstack([-4 + t, 0 * t]), np.hstack([4 - t, 0.3 + 0 * t]), np.hstack([0 * t, -3 + t])])
    out = p.predict(history)
    assert out.forecasts.shape == (3, 12, 2) and out.effects.shape == (3, 3)
    # Walking +x at 1 m/s, agent 0 keeps heading roughly that way.
    assert out.forecasts[0, -1, 0] > history[0, -1, 0] + 2.0
    assert np.isnan(np.diag(out.effects)).all() and (out.effects[~np.eye(3, dtype=bool)] >= 0).all()


def test_models_folder_under_50_mb():
    assert sum(f.stat().st_size for f in MODELS.iterdir()) < 50 * 2 ** 20
