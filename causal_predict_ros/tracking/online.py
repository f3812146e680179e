"""Online prediction from a stream of track frames: the path the predictor node and ``bag eval`` share.

Frames go into a :class:`TrackHistory`; a window (ids, 0.4 s histories ending at the newest stamp)
goes through :meth:`Predictor.predict`; effects on agents seen at only one step are left out (NaN,
so no table row); each estimated effect gets a category by the simulator's rule
(non-causal / ambiguous / causal by size; direct when the neighbour was in the agent's visibility-
filtered neighbour set during the observed history, indirect otherwise).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sim.labels import categorise
from ..sim.visibility import neighbour_sets
from .history import TrackHistory

ROBOT_ID = 0xFFFFFFFF   # the robot's reserved agent id (odometry input)
# Effects on an agent seen at fewer grid steps are not reported: with one position and no velocity its
# forecast is a guess from the neighbours alone, and removing one moves the guess by metres where the
# simulator's true effect is zero (on the live crowd, 87 of the 105 pairs estimated above 0.5 m with a
# true effect below 0.02 m had a one-step agent: docs/tools/live_effects.py).
MIN_STEPS_FOR_EFFECTS = 2


@dataclass
class Window:
    stamp: float
    ids: np.ndarray        # (n,)
    history: np.ndarray    # (n, 8, 2), NaN where not observed


@dataclass
class FrameResult:
    stamp: float
    ids: np.ndarray
    positions: np.ndarray          # (n, 2) at the stamp
    forecasts: np.ndarray          # (n, 12, 2)
    effects: np.ndarray | None     # (n, n) [i, j], NaN diagonal
    category: np.ndarray | None    # (n, n) uint8


class OnlinePredictor:
    def __init__(self, predictor, effects: bool = True, history: TrackHistory | None = None,
                 effects_predictor=None):
        """``effects_predictor``: what computes the effects (default: ``predictor``; the node passes an
        EffectsProcess), anything with ``predict(history, effects=True)``."""
        self.predictor, self.effects = predictor, effects
        self.effects_predictor = effects_predictor or predictor
        self.history = history or TrackHistory()

    def add(self, stamp: float, ids, positions) -> Window:
        """Add a frame (raises FrameError, changing nothing) and return the window ending at it."""
        self.history.update(stamp, ids, positions)
        ids, hist = self.history.window()
        return Window(stamp, ids, hist)

    def forecast(self, window: Window) -> FrameResult:
        """Forecasts only (one forward pass): what a planner needs first."""
        out = self.predictor.predict(window.history, effects=False)
        return FrameResult(window.stamp, window.ids, window.history[:, -1].copy(), out.forecasts, None, None)

    def predict(self, window: Window) -> FrameResult:
        """Forecasts and, when this predictor estimates them, every neighbour's effect and its category."""
        if not self.effects:
            return self.forecast(window)
        out = self.effects_predictor.predict(window.history, effects=True)
        effects = out.effects
        effects[np.isfinite(window.history).all(-1).sum(-1) < MIN_STEPS_FOR_EFFECTS] = np.nan
        direct = neighbour_sets(window.history).any(axis=1)
        return FrameResult(window.stamp, window.ids, window.history[:, -1].copy(), out.forecasts, effects,
                           categorise(effects, direct))
