"""The prediction path shared by the predictor node, ``bag eval`` and ``eval``."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from . import checkpoint
from .autobots import OBS, PRED

MODELS_DIR = Path(__file__).resolve().parents[2] / "models"


@dataclass
class Prediction:
    forecasts: np.ndarray          # (N, 12, 2) world frame; NaN for agents without a last observation
    effects: np.ndarray | None     # (N, N): effects[i, j] of removing j on i's forecast, metres; NaN diagonal


def resolve_model(name_or_path) -> Path:
    """A path, or the name of a shipped model (``synthetic_ranking`` or ``synthetic_ranking.pt``)."""
    p = Path(name_or_path)
    if p.exists() or p.parent != Path("."):
        return p
    shipped = MODELS_DIR / (p.name if p.suffix == ".pt" else p.name + ".pt")
    return shipped if shipped.exists() else p


class Predictor:
    def __init__(self, model: torch.nn.Module, metadata: dict | None = None):
        self.model = model.eval()
        self.metadata = metadata or {}

    @classmethod
    def load(cls, path, threads: int | None = None) -> "Predictor":
        """Load a checkpoint (raises ModelLoadError). ``threads`` sets torch's intra-op thread count."""
        if threads is not None:
            torch.set_num_threads(int(threads))
        model, metadata = checkpoint.load(resolve_model(path))
        return cls(model, metadata)

    @staticmethod
    def check_history(history, batched: bool = False) -> np.ndarray:
        """A float64 copy of (N, 8, 2) histories, or (B, N, 8, 2) when batched; ValueError otherwise."""
        h = np.array(history, dtype=np.float64, copy=True)
        shape = "(B, N, 8, 2)" if batched else "(N, 8, 2)"
        if h.ndim != (4 if batched else 3) or h.shape[-2:] != (OBS, 2):
            raise ValueError(f"history must have shape {shape}, got {h.shape}")
        if np.isinf(h).any():
            raise ValueError("history contains inf values")
        return h

    def _forward(self, h: np.ndarray, keep: np.ndarray, only: int | None = None) -> np.ndarray:
        """World forecasts (B, V, N, 12, 2) of histories h (B, N, 8, 2) (NaN = unobserved) under the
        variants keep (B, V, N)."""
        valid = np.isfinite(h).all(-1)
        # Work in float32 about each scene's first valid point: the model is translation invariant
        # (every agent in its own frame); this only keeps float32 precise far from the origin.
        first = np.argmax(valid.reshape(len(h), -1), axis=1)
        anchor = np.nan_to_num(h.reshape(len(h), -1, 2)[np.arange(len(h)), first])[:, None, None]
        hist = torch.from_numpy(np.nan_to_num(h - anchor).astype(np.float32))
        with torch.inference_mode():
            mu = self.model(hist, torch.from_numpy(valid), torch.from_numpy(keep), only)["mu"].double().numpy()
        return mu + anchor[:, None]

    def forecast(self, histories, agent: int | None = None) -> np.ndarray:
        """Forecasts of a batch of scenes: (B, N, 8, 2) -> (B, N, 12, 2), NaN without a last observation.

        With ``agent``, only that slot is decoded (every agent still shapes it): (B, 12, 2).
        """
        h = self.check_history(histories, batched=True)
        if len(h) == 0 or h.shape[1] == 0:
            return np.full(h.shape[:2] + (PRED, 2), np.nan)
        valid = np.isfinite(h).all(-1)
        if agent is not None:
            mu = self._forward(h, valid.any(-1)[:, None], agent)[:, 0, 0]
            return np.where(valid[:, agent, -1, None, None], mu, np.nan)
        mu = self._forward(h, valid.any(-1)[:, None])[:, 0]
        return np.where(valid[:, :, -1, None, None], mu, np.nan)

    def predict(self, history, effects: bool = True) -> Prediction:
        h = self.check_history(history)
        N = h.shape[0]
        if N == 0:
            return Prediction(np.zeros((0, PRED, 2)), np.zeros((0, 0)) if effects else None)
        valid = np.isfinite(h).all(-1)
        seen = valid.any(-1)
        if effects:
            keep = np.tile(seen, (N + 1, 1))
            keep[np.arange(1, N + 1), np.arange(N)] = False
        else:
            keep = seen[None]
        mu = self._forward(h[None], keep[None])[0]
        has_forecast = valid[:, -1]
        forecasts = np.where(has_forecast[:, None, None], mu[0], np.nan)
        out_effects = None
        if effects:
            gap = np.linalg.norm(mu[1:] - mu[0][None], axis=-1).mean(-1)     # [j, i]
            out_effects = gap.T.copy()
            out_effects[~has_forecast] = np.nan
            out_effects[np.arange(N), np.arange(N)] = np.nan
        return Prediction(forecasts, out_effects)
