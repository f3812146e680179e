"""Scoring a live (or replayed) run from its topics: forecast ADE/FDE against the tracks that came later,
a constant-velocity reference on the same agents, and the online causal error against ground truth.

Everything is keyed by header stamps, so a run at any speed (``real_time_factor``, a bag replay)
scores the same. A forecast is scored when the agent's track exists at all 12 future steps and 0.4 s
before the forecast, so that constant velocity is scored on exactly the same agents.
"""
from __future__ import annotations

import numpy as np

from .. import stamps
from ..constants import DIRECT_CAUSAL, FRAME_DT, INDIRECT_CAUSAL, NON_CAUSAL, PRED_FRAMES
from .metrics import constant_velocity

MATCH_MS = 51       # a track frame within this of a forecast step's time stands for it


class OnlineScorer:
    def __init__(self) -> None:
        self.tracks: dict[int, dict[int, np.ndarray]] = {}     # ms -> id -> (2,)
        self.pending: list[tuple[float, dict]] = []             # forecasts waiting for their future
        self.ade: list[float] = []                              # m, per scored forecast
        self.fde: list[float] = []
        self.cv_ade: list[float] = []                           # constant velocity, same agents
        self.cv_fde: list[float] = []
        self.effects: dict[int, dict] = {}
        self.truth: dict[int, dict] = {}
        self.effect_pairs: list[tuple[float, float, int]] = []  # (estimated, true, true category)

    def _at(self, stamp: float) -> dict | None:
        return stamps.nearest(self.tracks, stamp, MATCH_MS)

    def add_tracks(self, stamp: float, ids, positions) -> None:
        self.tracks[stamps.ms(stamp)] = {int(i): np.asarray(p, float) for i, p in zip(ids, positions)}
        self._score_ready(stamp)

    def add_forecasts(self, stamp: float, forecasts: dict) -> None:
        self.pending.append((stamp, forecasts))

    def _score_ready(self, now: float) -> None:
        horizon = PRED_FRAMES * FRAME_DT
        keep = []
        for stamp, forecasts in self.pending:
            if now < stamp + horizon - 1e-6:
                keep.append((stamp, forecasts))
                continue
            future = [f for k in range(PRED_FRAMES) if (f := self._at(stamp + FRAME_DT * (k + 1))) is not None]
            present, before = self._at(stamp), self._at(stamp - FRAME_DT)
            if len(future) < PRED_FRAMES or present is None:
                continue
            for i, f in forecasts.items():
                # Scored where constant velocity can be too (the agent seen 0.4 s earlier): same agents.
                if (not all(i in fr for fr in future) or not np.isfinite(f).all() or before is None
                        or i not in before or i not in present):
                    continue
                truth = np.stack([fr[i] for fr in future])
                cv = constant_velocity(present[i], before[i])
                for forecast, ade, fde in ((f, self.ade, self.fde), (cv, self.cv_ade, self.cv_fde)):
                    d = np.linalg.norm(forecast - truth, axis=-1)
                    ade.append(d.mean())
                    fde.append(d[-1])
        self.pending = keep
        oldest = stamps.ms(now - horizon - 2 * FRAME_DT)
        for k in [k for k in self.tracks if k < oldest]:
            del self.tracks[k]

    def add_effects(self, stamp: float, effects: dict) -> None:
        self._pair(stamps.ms(stamp), effects, None)

    def add_truth(self, stamp: float, truth: dict) -> None:
        self._pair(stamps.ms(stamp), None, truth)

    def _pair(self, k: int, effects, truth) -> None:
        if effects is not None:
            self.effects[k] = effects
        if truth is not None:
            self.truth[k] = truth
        if k in self.effects and k in self.truth:
            est, gt = self.effects.pop(k), self.truth.pop(k)
            for pair, (true_effect, category) in gt.items():
                if pair in est:
                    self.effect_pairs.append((est[pair][0], true_effect, category))
        for store in (self.effects, self.truth):
            for old in [o for o in store if o < k - 20_000]:
                del store[old]

    def summary(self) -> dict:
        def mean(v):
            return float(np.mean(v)) if len(v) else None
        out = {"scored": len(self.ade), "ade": mean(self.ade), "fde": mean(self.fde),
               "cv_ade": mean(self.cv_ade), "cv_fde": mean(self.cv_fde), "effect_pairs": len(self.effect_pairs)}
        if self.effect_pairs:
            est, true, cat = (np.array(v) for v in zip(*self.effect_pairs))
            err = np.abs(est - true)
            out["ace"] = float(err.mean())
            for code, name in ((NON_CAUSAL, "ace_nc"), (DIRECT_CAUSAL, "ace_dc"), (INDIRECT_CAUSAL, "ace_ic")):
                out[name] = float(err[cat == code].mean()) if (cat == code).any() else None
        else:
            out.update(ace=None, ace_nc=None, ace_dc=None, ace_ic=None)
        return out
