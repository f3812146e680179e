"""The models in models/ load by name and meet SPEC.md's Predictor API; the folder stays small."""
from pathlib import Path

import numpy as np
import pytest

from causal_predict_ros import Predictor

MODELS = Path(__file__).resolve().parents[1] / "models"


@pytest.mark.parametrize("name", ["synthetic_baseline", "synthetic_ranking"])
def test_shipped_model_predicts(name):
    assert (MODELS / f"{name}.pt").exists() and (MODELS / f"{name}.md").exists()
    p = Predictor.load(name)
    assert p.metadata["method"] in ("baseline", "ranking")
    t = np.arange(8)[:, None] * 0.4
    history = np.stack([np.hstack([-4 + t, 0 * t]), np.hstack([4 - t, 0.3 + 0 * t]), np.hstack([0 * t, -3 + t])])
    out = p.predict(history)
    assert out.forecasts.shape == (3, 12, 2) and out.effects.shape == (3, 3)
    # Walking +x at 1 m/s, agent 0 keeps heading roughly that way.
    assert out.forecasts[0, -1, 0] > history[0, -1, 0] + 2.0
    assert np.isnan(np.diag(out.effects)).all() and (out.effects[~np.eye(3, dtype=bool)] >= 0).all()


def test_models_folder_under_50_mb():
    assert sum(f.stat().st_size for f in MODELS.iterdir()) < 50 * 2 ** 20
