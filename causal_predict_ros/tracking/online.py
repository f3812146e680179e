"""Online prediction from a stream of track frames: the predictor node's path, free of ROS.

Frames go into a :class:`TrackHistory`; a window (ids, 0.4 s histories ending at the newest stamp)
goes through :meth:`Predictor.predict`; effects on agents seen at only one step are left out (NaN,
so no table row); each estimated effect gets a category by the simulator's rule
(non-causal / ambiguous / causal by size; direct when the neighbour was in the agent's visibility-
filtered neighbour set during the observed history, indirect otherwise).

Work per frame is bounded whatever arrives (:class:`Limits`): a frame with more than ``max_agents``
agents keeps the ones nearest its centre (the robot when there is one, otherwise the median of the
frame's positions, which a few far-off outliers cannot move), and the effects pass, whose cost grows
with the square of the crowd (the removal pass; an effect head's rollout prior too), runs on at most
``max_effect_agents`` of them, nearest the same centre.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..constants import PRED_FRAMES
from ..errors import FrameError
from ..sim.labels import categorise
from ..sim.visibility import neighbour_sets
from .history import MAX_COORDINATE, Associator, TrackHistory, check_frame
from .prior_cache import StalePrior

if TYPE_CHECKING:                      # the core's torch stays out of the bag tools' imports
    from ..model.predictor import Encoded

ROBOT_ID = 0xFFFFFFFF   # the robot's reserved agent id (odometry input)
# Effects on an agent seen at fewer grid steps are not reported: with one position and no velocity its
# forecast is a guess from the neighbours alone, and removing one moves the guess by metres where the
# simulator's true effect is zero (on the live crowd, 87 of the 105 pairs estimated above 0.5 m with a
# true effect below 0.02 m had a one-step agent: docs/notebook/probes/live_effects.py).
MIN_STEPS_FOR_EFFECTS = 2


@dataclass(frozen=True)
class Limits:
    max_agents: int = 100          # agents kept from one frame
    max_effect_agents: int = 40    # agents the removal pass runs on
    max_coordinate: float = MAX_COORDINATE   # m: |x| or |y| beyond this rejects the frame

    @property
    def max_tracks(self) -> int:
        """Tracks (and PoseArray associations) remembered at most: room for ten full frames of strangers."""
        return 10 * self.max_agents


@dataclass
class Window:
    stamp: float
    ids: np.ndarray        # (n,)
    history: np.ndarray    # (n, 8, 2), NaN where not observed
    centre: np.ndarray     # (2,) the point agents are kept nearest to
    cut: bool = False      # the frame had more than max_agents agents
    resets: int = 0        # the histories' resets before this window (TrackHistory.resets)


def _forecasts(window: Window, forecasts: np.ndarray) -> FrameResult:
    return FrameResult(window.stamp, window.ids, window.history[:, -1].copy(), forecasts, None, None)


def nearest(positions: np.ndarray, centre: np.ndarray, k: int) -> np.ndarray:
    """Indices of the ``k`` rows of ``positions`` nearest ``centre``, in their original order."""
    if len(positions) <= k:
        return np.arange(len(positions))
    d = np.linalg.norm(positions - centre, axis=-1)
    return np.sort(np.argpartition(d, k - 1)[:k])


def frame_centre(positions: np.ndarray) -> np.ndarray:
    return np.median(positions, axis=0) if len(positions) else np.zeros(2)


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
                 effects_predictor=None, limits: Limits = Limits()):
        """``effects_predictor``: what computes the effects (default: ``predictor``; the node passes an
        EffectsProcess), anything with ``predict(history, effects=True, prior=None)`` and, for
        :meth:`effects_of`, ``head_effects(encoded, prior)``."""
        self.predictor, self.effects, self.limits = predictor, effects, limits
        self.effects_predictor = effects_predictor or predictor
        self.associator = Associator(max_tracks=limits.max_tracks)
        self.history = history or TrackHistory(max_coordinate=limits.max_coordinate,
                                               max_tracks=limits.max_tracks)

    def add(self, stamp: float, ids, positions, robot=None) -> Window:
        """Add a frame (raises FrameError, changing nothing) and return the window ending at it.

        ``ids`` None: anonymous detections, given ids by nearest-neighbour association. ``robot``
        (x, y): the robot joins the frame as agent ROBOT_ID and is the centre a large frame is cut around."""
        centre, cut = self.update(stamp, ids, positions, robot)
        ids, hist = self.history.window()
        if centre is None:                      # the frame passed its checks: (n, 2) finite positions
            centre = frame_centre(np.asarray(positions, np.float64))
        return Window(stamp, ids, hist, centre, cut, self.history.resets)

    def update(self, stamp: float, ids, positions, robot=None) -> tuple[np.ndarray | None, bool]:
        """:meth:`add` without building the window (bag convert reads the histories its own way); returns
        the centre (None where the frame was not cut and there is no robot: nothing needed it) and whether
        the frame was cut."""
        anonymous = ids is None
        ids, positions = check_frame(np.arange(len(positions)) if anonymous else ids, positions,
                                     self.limits.max_coordinate)
        centre = robot_at = None
        if robot is not None:                   # the robot joins the frame: the same checks as its agents
            centre = robot_at = np.asarray(robot, np.float64).reshape(2)
            check_frame([ROBOT_ID], robot_at[None], self.limits.max_coordinate)
            if not anonymous and ROBOT_ID in ids:
                raise FrameError(f"a tracked agent has the robot's reserved id {ROBOT_ID}")
        cut = len(positions) > self.limits.max_agents
        if cut:
            centre = frame_centre(positions) if centre is None else centre
            keep = nearest(positions, centre, self.limits.max_agents)
            ids, positions = ids[keep], positions[keep]
        before = self.associator.snapshot()
        if anonymous:
            ids = self.associator.assign(stamp, positions)
        if robot_at is not None:
            ids, positions = np.append(ids, ROBOT_ID), np.vstack([positions, robot_at])
        try:
            self.history.update_checked(stamp, ids, positions)
        except FrameError:
            self.associator.restore(before)         # a refused frame leaves no trace in the association
            raise
        return centre, cut

    def forecast(self, window: Window) -> FrameResult:
        """Forecasts only (one forward pass): what a planner needs first."""
        return _forecasts(window, self.predictor.predict(window.history, effects=False).forecasts)

    def forecast_encoded(self, window: Window) -> tuple[FrameResult, Encoded | None]:
        """:meth:`forecast`, and the encoding it came from for :meth:`effects_of` (an effect head)."""
        if len(window.ids) == 0:
            return self.forecast(window), None
        out, encoded = self.predictor.forecast_encoded(window.history)
        return _forecasts(window, out.forecasts), encoded

    def effects_of(self, window: Window, forecast: FrameResult, encoded: Encoded | None,
                   prior: StalePrior | None) -> FrameResult:
        """What :meth:`predict` gives with ``prior``, from :meth:`forecast_encoded`'s forecast and encoding
        of the window: only the head runs, unless there is no prior (the whole pass then computes its
        own) or the effects pass is limited to fewer agents than the window has."""
        rows = self.effect_agents(window)
        if encoded is None or prior is None or len(rows) < len(window.ids):
            return self.predict(window, prior)
        effects = self.effects_predictor.head_effects(encoded, prior.filled(window.history))
        return self._result(window, rows, forecast.forecasts, effects, prior)

    def effect_agents(self, window: Window) -> np.ndarray:
        """Rows of the window the effects pass runs on: the ``max_effect_agents`` nearest its centre."""
        return nearest(window.history[:, -1], window.centre, self.limits.max_effect_agents)

    def predict(self, window: Window, prior: StalePrior | None = None) -> FrameResult:
        """Forecasts and, when this predictor estimates them, every neighbour's effect and its category.

        ``prior``: an effect head's rollout prior for the window's agents, looked up in a PriorCache (the
        node's); without one the pass computes it. Agents the prior does not know get no effects."""
        if not self.effects:
            return self.forecast(window)
        rows = self.effect_agents(window)
        given = None if prior is None else prior.filled(window.history)[np.ix_(rows, rows)]
        out = self.effects_predictor.predict(window.history[rows], effects=True, prior=given)
        return self._result(window, rows, out.forecasts, out.effects, prior)

    def _result(self, window: Window, rows: np.ndarray, forecasts_rows, effects_rows,
                prior: StalePrior | None) -> FrameResult:
        n = len(window.ids)
        forecasts, effects = np.full((n, PRED_FRAMES, 2), np.nan), np.full((n, n), np.nan)
        forecasts[rows], effects[np.ix_(rows, rows)] = forecasts_rows, effects_rows
        effects[np.isfinite(window.history).all(-1).sum(-1) < MIN_STEPS_FOR_EFFECTS] = np.nan
        if prior is not None:                   # the head read no prior for these pairs
            effects[~prior.known] = np.nan
            effects[:, ~prior.known] = np.nan
        direct = np.any(neighbour_sets(window.history), axis=1)
        return FrameResult(window.stamp, window.ids, window.history[:, -1].copy(), forecasts, effects,
                           categorise(effects, direct))
