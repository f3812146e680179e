"""The newest rollout prior of an effect head (sim/prior.py), kept by track id.

An effect head's pass is nine tenths rollout prior (docs/notebook/2026-12-20-effect-coverage.md), and
a prior a frame or two old costs the head little in a dense crowd and some ranking in an open one
(docs/notebook/2026-12-20-stale-prior.md). So the predictor node computes the prior in a process of its
own at the rate the CPU allows and runs the head, half a forecast pass or less, on nearly every frame with
the newest prior there is: :meth:`PriorCache.lookup` maps it onto the frame's agents by id. An agent the
prior has not seen gets no effects (neither on it nor of it) until a newer prior has it; its pairs read
a rollout prior of 0, which also reaches the head's paths through third agents, and the who-looks-direct
channel from the frame's own tracks (:meth:`StalePrior.filled`). A prior from before the track
histories were last reset (time jumped) is never used.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from ..constants import PRIOR_CHANNELS
from ..sim.prior import looks_direct

# s: an older prior is not used (six model frames). An old prior costs the head some ranking, less in a
# dense crowd (docs/notebook/2026-12-21-head-trade.md, "How old a prior").
MAX_PRIOR_AGE = 2.4


@dataclass(frozen=True)
class StalePrior:
    values: np.ndarray     # (n, n, guesses) for the agents asked about; 0 where one of the pair is unknown
    known: np.ndarray      # (n,) bool: the agent is in the prior
    age: float             # s between the prior's tracks and the frame's

    def filled(self, history: np.ndarray) -> np.ndarray:
        """:attr:`values`, where one of the pair is unknown and the prior has the who-looks-direct
        channel (sim/prior.py), with that channel read from the frame's own ``history`` (n, T, 2)
        instead of 0 ("not direct"): the head reaches known pairs through third agents too."""
        if self.known.all() or self.values.shape[-1] < PRIOR_CHANNELS:
            return self.values
        newer = ~self.known[:, None] | ~self.known[None, :]
        values = self.values.copy()
        values[newer, -1] = looks_direct(history)[newer]
        return values


class PriorCache:
    def __init__(self, max_age: float = MAX_PRIOR_AGE):
        self.max_age = max_age
        self._latest: tuple[float, int, np.ndarray, np.ndarray] | None = None
        self._lock = threading.Lock()
        self.stored = 0

    def store(self, stamp: float, ids, values, resets: int = 0) -> None:
        """The prior (n, n, guesses) of the agents ``ids`` (n,), from the tracks at ``stamp``, after the
        histories' ``resets``-th reset (TrackHistory.resets)."""
        ids = np.asarray(ids).reshape(-1)
        values = np.asarray(values)
        if values.shape[:2] != (len(ids), len(ids)) or values.ndim != 3:
            raise ValueError(f"prior must be ({len(ids)}, {len(ids)}, guesses), got {values.shape}")
        order = np.argsort(ids, kind="stable")
        with self._lock:
            self._latest = (float(stamp), int(resets), ids[order], values[np.ix_(order, order)])
            self.stored += 1

    def holds(self, resets: int = 0) -> bool:
        """Whether a prior from after the histories' ``resets``-th reset is stored, however old."""
        with self._lock:
            latest = self._latest
        return latest is not None and latest[1] == resets

    def lookup(self, stamp: float, ids, resets: int = 0) -> StalePrior | None:
        """The newest prior for the agents ``ids`` at ``stamp``; None when there is none, when it is more
        than ``max_age`` from ``stamp`` (either way: the prior worker may have taken a newer frame than
        the one asked about), or when the histories were reset since (``resets`` differs)."""
        with self._lock:
            latest = self._latest
        if latest is None:
            return None
        then, stored_resets, stored_ids, stored = latest
        age = float(stamp) - then
        if stored_resets != resets or abs(age) > self.max_age:
            return None
        ids = np.asarray(ids).reshape(-1)
        at = np.minimum(np.searchsorted(stored_ids, ids), max(len(stored_ids) - 1, 0))
        known = (stored_ids[at] == ids) if len(stored_ids) else np.zeros(len(ids), bool)
        values = np.zeros((len(ids), len(ids), stored.shape[-1]), stored.dtype)
        k = np.flatnonzero(known)
        values[np.ix_(k, k)] = stored[np.ix_(at[k], at[k])]
        return StalePrior(values, known, age)
