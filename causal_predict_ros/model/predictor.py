"""The prediction path shared by the predictor node, ``causal-predict eval`` and training's validation."""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..constants import EFFECT_ESTIMATORS
from ..errors import ConfigError
from . import allocator, checkpoint
from .autobots import PRED, Forecaster
from .histories import check_history
from .removal import removal_effects

_PACKAGE = "causal_predict_ros"


def _own_models_dir() -> Path:
    """Where this copy of the package keeps its shipped models: ``<prefix>/share/causal_predict_ros/models``
    when it runs installed (colcon, pip: setup.py's data_files; the package itself is then in
    ``<prefix>/lib/pythonX.Y/site-packages``), else the source checkout's ``models/`` (editable install)."""
    package_dir = Path(__file__).resolve().parents[1]
    site = package_dir.parent
    if site.name in ("site-packages", "dist-packages"):
        for prefix in site.parents[:3]:     # lib/pythonX.Y/site-packages, lib/python3/dist-packages, Lib/site-packages
            share = prefix / "share" / _PACKAGE / "models"
            if share.is_dir():
                return share
    return site / "models"                  # a source checkout (editable install, tests, bench)


MODELS_DIR = _own_models_dir()


def shipped_model_dirs() -> list[Path]:
    """The folders a model name is looked up in, in order: this copy's own (MODELS_DIR), then the share
    folder of the package as registered in the ament index (AMENT_PREFIX_PATH) and under sys.prefix."""
    dirs = [MODELS_DIR]
    if os.environ.get("AMENT_PREFIX_PATH"):
        try:
            from ament_index_python.packages import get_package_prefix
            dirs.append(Path(get_package_prefix(_PACKAGE)) / "share" / _PACKAGE / "models")
        except (ImportError, LookupError, OSError, ValueError):     # no ament index, or not registered in it
            pass
    dirs.append(Path(sys.prefix) / "share" / _PACKAGE / "models")
    return list(dict.fromkeys(dirs))


@dataclass
class Encoded:
    """A forward pass's encoding of scenes, kept for the effect head (Predictor.head_effects)."""
    history: np.ndarray            # (B, N, 8, 2) as checked
    mu: torch.Tensor               # (B, N, 12, 2) forecasts about the anchor
    memory: torch.Tensor           # (B, 1, N, T, d)
    pairs: torch.Tensor            # (B, N, T, N, 7) the pairs' geometry
    valid: torch.Tensor            # (B, N, T)
    anchor: np.ndarray             # (B, 1, 1, 2)

    def __reduce__(self):
        # Pickled as plain arrays: over a multiprocessing pipe torch's own reducers would move every
        # tensor into shared memory and pass a file descriptor for each (the effects process gets one
        # encoding a frame).
        return _encoded_from_arrays, (self.history, self.mu.numpy(), self.memory.numpy(), self.pairs.numpy(),
                                      self.valid.numpy(), self.anchor)


def _encoded_from_arrays(history, mu, memory, pairs, valid, anchor) -> Encoded:
    return Encoded(history, torch.from_numpy(mu), torch.from_numpy(memory), torch.from_numpy(pairs),
                   torch.from_numpy(valid), anchor)


@dataclass
class Prediction:
    forecasts: np.ndarray          # (N, 12, 2) world frame; NaN for agents without a last observation
    effects: np.ndarray | None     # (N, N): effects[i, j] of j on i, metres (Predictor.estimator); NaN diagonal


def resolve_model(name_or_path) -> Path:
    """A path, or the name of a shipped model (``synthetic_ranking`` or ``synthetic_ranking.pt``), looked
    up in shipped_model_dirs(); a name found nowhere comes back as it is (loading it then fails)."""
    p = Path(name_or_path)
    if p.exists() or p.parent != Path("."):
        return p
    name = p.name if p.suffix == ".pt" else p.name + ".pt"
    for folder in shipped_model_dirs():
        if (folder / name).is_file():
            return folder / name
    return p


def choose_estimator(model: Forecaster, estimator: str = "model") -> str:
    """The estimator ``estimator`` names for ``model``: "removal" or "head"; ConfigError (a ValueError)
    if it cannot."""
    if estimator not in EFFECT_ESTIMATORS:
        raise ConfigError(f"effect estimator must be one of {', '.join(EFFECT_ESTIMATORS)}, not {estimator!r}")
    if estimator == "model":
        return "head" if model.effect_head is not None else "removal"
    if estimator == "head" and model.effect_head is None:
        raise ConfigError("effect estimator 'head' needs a model with an effect head; this one has none")
    return estimator


class Predictor:
    def __init__(self, model: Forecaster, metadata: dict | None = None, estimator: str = "model"):
        self.model = model.eval()
        self.metadata = metadata or {}
        self.estimator = choose_estimator(model, estimator)

    @classmethod
    def load(cls, path, threads: int | None = None, retain_memory: bool = True, estimator: str = "model") -> Predictor:
        """Load a checkpoint (raises ModelLoadError). ``threads`` sets torch's intra-op thread count;
        ``retain_memory`` has this process keep freed memory for the next call (allocator.py: the
        removal pass runs faster without page faults, at its peak resident size); ``estimator``: how
        ``predict`` estimates effects (constants.EFFECT_ESTIMATORS; ConfigError for one the model cannot run)."""
        if threads is not None:
            torch.set_num_threads(int(threads))
        if retain_memory:
            allocator.retain_freed_memory()
        model, metadata = checkpoint.load(resolve_model(path))
        return cls(model, metadata, estimator)

    check_history = staticmethod(check_history)

    @staticmethod
    def _tensors(h: np.ndarray):
        """Histories h (B, N, 8, 2) (NaN = unobserved) as float32 tensors about each scene's first valid
        point, the validity mask, and that anchor (B, 1, 1, 2). The model is translation invariant (every
        agent in its own frame): the anchor only keeps float32 precise far from the origin."""
        valid = np.isfinite(h).all(-1)
        first = np.argmax(valid.reshape(len(h), -1), axis=1)
        anchor = np.nan_to_num(h.reshape(len(h), -1, 2)[np.arange(len(h)), first])[:, None, None]
        hist = torch.from_numpy(np.nan_to_num(h - anchor).astype(np.float32))
        return hist, torch.from_numpy(valid), anchor

    def _forward(self, h: np.ndarray, only: int | None = None) -> np.ndarray:
        """World forecasts (B, N, 12, 2) of histories h (B, N, 8, 2), or (B, 1, 12, 2) with ``only``."""
        hist, valid, anchor = self._tensors(h)
        with torch.inference_mode():
            mu = self.model(hist, valid, only=only)["mu"][:, 0].double().numpy()
        return mu + anchor

    def forecast(self, histories, agent: int | None = None) -> np.ndarray:
        """Forecasts of a batch of scenes: (B, N, 8, 2) -> (B, N, 12, 2), NaN without a last observation.

        With ``agent``, only that slot is decoded (every agent still shapes it): (B, 12, 2).
        """
        h = self.check_history(histories, batched=True)
        if len(h) == 0 or h.shape[1] == 0:
            return np.full(h.shape[:2] + (PRED, 2), np.nan)
        valid = np.isfinite(h).all(-1)
        # Slots after the last observed agent (a dataset's padding) change nothing: they are not passed.
        seen = valid.any((0, 2))
        n = max(int(len(seen) - np.argmax(seen[::-1])) if seen.any() else 1, 1)
        if agent is not None:
            mu = self._forward(h[:, :max(n, agent + 1)], agent)[:, 0]
            return np.where(valid[:, agent, -1, None, None], mu, np.nan)
        out = np.full(h.shape[:2] + (PRED, 2), np.nan)
        out[:, :n] = np.where(valid[:, :n, -1, None, None], self._forward(h[:, :n]), np.nan)
        return out

    def rollout_prior(self, history) -> np.ndarray | None:
        """The rollout prior (N, N, guesses) the effect head reads for a history (N, 8, 2) (sim/prior.py),
        None for a model whose head reads none (or that has no head)."""
        settings = None if self.model.effect_head is None else self.model.prior_settings()
        return None if settings is None else settings.effects(self.check_history(history)[None])[0]

    def _encode(self, h: np.ndarray) -> Encoded:
        hist, valid, anchor = self._tensors(h)
        with torch.inference_mode():
            out = self.model(hist, valid)
        return Encoded(h, out["mu"][:, 0], out["memory"], out["pairs"], valid, anchor)

    def _head(self, encoded: Encoded, prior: np.ndarray | None) -> torch.Tensor:
        """The head's effects (B, N, N) for an encoding. An agent never observed has no history to
        remove: like the removal estimate, its effect is exactly 0."""
        # The node gives the prior (computed in a process of its own): the settings are read only without one.
        if prior is None and (settings := self.model.prior_settings()) is not None:
            prior = settings.effects(encoded.history)
        given = None if prior is None else torch.from_numpy(np.asarray(prior, np.float32))
        with torch.inference_mode():
            effects = self.model.pair_effects(encoded.memory, encoded.pairs, encoded.valid, given)
        return torch.where(encoded.valid.any(-1)[:, None], effects, 0.0)

    def forecast_encoded(self, history) -> tuple[Prediction, Encoded]:
        """:meth:`predict` without effects, and the encoding it came from, for :meth:`head_effects` of the
        same scene afterwards (the node publishes the forecasts before the head runs). Head estimator only."""
        if self.estimator != "head":
            raise ValueError("forecast_encoded needs the head estimator")
        h = self.check_history(history)
        if len(h) == 0:
            raise ValueError("forecast_encoded needs at least one agent")
        encoded = self._encode(h[None])
        return Prediction(self._forecasts_of(encoded), None), encoded

    def head_effects(self, encoded: Encoded, prior=None) -> np.ndarray:
        """Effects (N, N) as :meth:`predict` returns them, from :meth:`forecast_encoded`'s encoding;
        ``prior`` as for :meth:`predict`."""
        if prior is not None:
            prior = self._check_prior(prior, encoded.history.shape[1])
        return self._effects_of(encoded, prior)

    def _forecasts_of(self, encoded: Encoded) -> np.ndarray:
        """World forecasts (N, 12, 2) of a one-scene encoding."""
        return self._world(encoded.mu[0].double().numpy(), encoded.history[0], encoded.anchor[0])

    def _effects_of(self, encoded: Encoded, prior: np.ndarray | None) -> np.ndarray:
        """Published effects (N, N) of a one-scene encoding, with a checked prior (N, N, guesses) or None."""
        return self._effects_out(self._head(encoded, None if prior is None else prior[None])[0], encoded.history[0])

    @staticmethod
    def _world(mu: np.ndarray, h: np.ndarray, anchor) -> np.ndarray:
        """Forecasts (N, 12, 2) about the anchor -> world, NaN for agents without a last observation."""
        has_forecast = np.isfinite(h[:, -1]).all(-1)
        return np.where(has_forecast[:, None, None], mu + anchor, np.nan)

    @staticmethod
    def _effects_out(gap: torch.Tensor, h: np.ndarray) -> np.ndarray:
        """Effects (N, N) as published: NaN rows for agents without a last observation, NaN diagonal."""
        out = gap.double().numpy()
        out[~np.isfinite(h[:, -1]).all(-1)] = np.nan
        out[np.arange(len(h)), np.arange(len(h))] = np.nan
        return out

    def _check_prior(self, prior, n: int) -> np.ndarray:
        guesses = self.model.cfg.effect_prior if self.estimator == "head" else 0
        if not guesses:
            raise ValueError("a prior is read only by the head estimator of a model whose head reads one")
        p = np.asarray(prior, np.float32)
        if p.shape != (n, n, guesses):
            raise ValueError(f"prior must have shape ({n}, {n}, {guesses}), got {p.shape}")
        if not np.isfinite(p).all() or (p < 0).any():
            raise ValueError("prior must be finite and >= 0 (metres)")
        return p

    def effect_rows(self, histories, agent: int) -> np.ndarray:
        """The effect head's estimates of every agent's effect on ``agent``, for a batch of scenes:
        (B, N, 8, 2) -> (B, N); 0 for agents never observed, NaN for ``agent`` itself and where it has no
        last observation. Needs estimator "head" (the removal estimator of a batch is ``forecast`` of
        each scene without the agent)."""
        if self.estimator != "head":
            raise ValueError("effect_rows needs the head estimator")
        encoded = self._encode(self.check_history(histories, batched=True))
        rows = self._head(encoded, None)[:, agent].double().numpy()
        rows[:, agent] = np.nan
        rows[~encoded.valid[:, agent, -1].numpy()] = np.nan
        return rows

    def predict(self, history, effects: bool = True, prior=None) -> Prediction:
        """Forecasts and (``effects``) every neighbour's effect for one scene's history (N, 8, 2).

        ``prior``: the head's rollout prior (N, N, guesses), as :meth:`rollout_prior` gives it for this
        history or a recent one (the predictor node passes one computed beside the forecasts:
        tracking/prior_cache.py); None computes it now. Only for the head estimator of a model whose
        head reads a prior (ValueError otherwise)."""
        h = self.check_history(history)
        N = h.shape[0]
        if prior is not None:
            prior = self._check_prior(prior, N)
        if N == 0:
            return Prediction(np.zeros((0, PRED, 2)), np.zeros((0, 0)) if effects else None)
        if not effects:
            return Prediction(self._world(self._forward(h[None])[0], h, 0.0), None)
        if self.estimator == "head":
            encoded = self._encode(h[None])
            return Prediction(self._forecasts_of(encoded), self._effects_of(encoded, prior))
        hist, valid, anchor = self._tensors(h[None])
        with torch.inference_mode():
            mu, gap = removal_effects(self.model, hist, valid)
        return Prediction(self._world(mu.double().numpy(), h, anchor[0]), self._effects_out(gap, h))
