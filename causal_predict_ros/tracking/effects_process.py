"""The effects pass (every neighbour's effect) in a process of its own, at a lower CPU priority.

In a thread beside the forecasts it would share the interpreter lock with them, and a thread at a
lower priority that holds the lock stalls every other thread of the node: a removal pass makes
thousands of small calls, so that happens all the time. A process shares neither; it is loaded once,
takes one history at a time over a pipe, and ends when its parent closes the pipe or dies.

:class:`EffectsProcess` runs a Predictor's effects pass, or only the effect head on an encoding the
parent computed for its forecasts; :class:`PriorProcess` only an effect head's rollout prior
(sim/prior.py: numba, no model loaded), which the node then hands to the head of later frames
(tracking/prior_cache.py).
"""
from __future__ import annotations

import ctypes
import gc
import multiprocessing
import os
import signal
import threading
import traceback
from typing import TYPE_CHECKING

import numpy as np

from ..constants import OBS_FRAMES
from ..errors import CausalPredictError, EffectsProcessError

if TYPE_CHECKING:       # not at run time: the prior process's child needs no model
    from ..model.predictor import Prediction

EFFECTS_NAME, PRIOR_NAME = "cp-effects", "cp-prior"     # the children's process names
LOWEST_NICENESS = 19    # Linux's lowest priority: a child's pass takes only the CPU everything else leaves


def _child_setup(threads: int, name: str) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)       # Ctrl-C reaches the whole group: the parent decides
    _set_process_name(name)
    import numba
    # An effect head's rollout prior (numba) on as many threads as torch gets: its default, every core,
    # took the node's forecast p95 from 49 to 82 ms in the 37-agent demo (docs/results.md, "The live demo").
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]


def _set_process_name(name: str) -> None:
    """The name ps, top and /proc/PID/comm show (Linux; elsewhere nothing): the children are otherwise
    indistinguishable "python -c from multiprocessing.spawn import spawn_main"."""
    try:
        libc = ctypes.CDLL(None)
        libc.prctl(15, name.encode()[:15], 0, 0, 0)     # PR_SET_NAME
    except (OSError, AttributeError):
        pass


def _lower_priority(niceness: int) -> None:
    """Every thread of this process ``niceness`` steps lower: on Linux a nice value is a thread's, and
    the warm-up may have started numba's or torch's workers, which os.nice in this thread left at the
    parent's. Threads started later inherit it."""
    try:
        threads = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:                                    # not Linux: the process's nice value, one call
        os.nice(niceness)
        return
    for tid in threads:
        try:
            os.setpriority(os.PRIO_PROCESS, tid,
                           min(LOWEST_NICENESS, os.getpriority(os.PRIO_PROCESS, tid) + niceness))
        except OSError:                                # a thread that ended meanwhile
            continue


def _answer(conn, compute, niceness: int) -> None:
    """Serve requests, at the lower priority ``niceness`` (every thread: _lower_priority), until the
    parent closes the pipe: each one's ``compute(request)``, or the traceback of what it raised (the
    parent logs it and goes on). What the child loaded before (its model, the rollout prior's numba
    code) it loaded at its parent's priority: compiled at the lowest one beside a busy node, the rollout
    took longer than the hostile-input test's 12 s stream and its warm-up (no prior at all), and a child
    stopped before it finished left numba nothing to cache for the next start."""
    _lower_priority(niceness)
    gc.collect()            # what the child loaded lives as long as it does: frozen, no full collection
    gc.freeze()             # walks it again
    conn.send("ready")
    while True:
        try:
            request = conn.recv()
        except (EOFError, OSError):
            return
        try:
            conn.send(compute(request))
        except Exception:
            conn.send(traceback.format_exc())


def _serve_effects(model: str, threads: int, niceness: int, estimator: str, conn) -> None:
    _child_setup(threads, EFFECTS_NAME)
    from ..model import allocator
    from ..model.predictor import Predictor
    allocator.no_primitive_cache()                     # the removal pass's shapes change every call
    try:
        predictor = Predictor.load(model, threads=threads, estimator=estimator)
        if predictor.estimator == "head":
            predictor.rollout_prior(np.zeros((1, OBS_FRAMES, 2)))      # compiled (or loaded from the cache) now
    except CausalPredictError as e:                    # reported to the parent, which raises it
        conn.send(f"{type(e).__name__}: {e}")
        return
    except Exception:                                  # a bug: the parent gets its traceback
        conn.send(traceback.format_exc())
        return

    def compute(request):
        kind, *args = request
        if kind == "head":                             # the effect head on the parent's encoding
            return predictor.head_effects(*args)
        if kind != "predict":
            raise ValueError(f"unknown request {kind!r}")
        history, prior = args
        out = predictor.predict(history, effects=True, prior=prior)
        return out.forecasts, out.effects
    _answer(conn, compute, niceness)


def _serve_prior(settings, threads: int, niceness: int, conn) -> None:
    _child_setup(threads, PRIOR_NAME)
    from ..model.histories import check_history

    def compute(history):
        return settings.effects(check_history(history)[None])[0]
    try:
        compute(np.zeros((1, OBS_FRAMES, 2)))          # a first request: compiled (or loaded from the cache) now
    except Exception:                                  # a bug: the parent gets its traceback
        conn.send(traceback.format_exc())
        return
    _answer(conn, compute, niceness)


class _Child:
    """A child process answering one request at a time over a pipe. A child found dead (killed, out of
    memory) is started anew before the next request (``restarts`` counts them); a request that it dies
    in raises EffectsProcessError."""

    def __init__(self, serve, args: tuple, name: str):
        self._serve, self._args, self._name = serve, args, name
        self.restarts = 0
        self._stopped = False
        self._lock = threading.Lock()       # stop() against a restart in _call()
        self._start()

    def _start(self) -> None:
        ctx = multiprocessing.get_context("spawn")     # no fork of a process with DDS threads
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=self._serve, args=(*self._args, child), daemon=True, name=self._name)
        self._proc.start()
        child.close()
        reply = self._receive()
        if reply != "ready":
            self.close()
            raise EffectsProcessError(f"{self._name} could not start: {reply}")

    def _receive(self):
        try:
            return self._conn.recv()
        except (EOFError, OSError):
            raise EffectsProcessError(f"{self._name} died (exit code {self._proc.exitcode})") from None

    def _call(self, request):
        with self._lock:
            if self._stopped:
                raise EffectsProcessError(f"{self._name} stopped")
            if not self._proc.is_alive():
                self.close()
                self._start()
                self.restarts += 1
        try:
            self._conn.send(request)
        except (BrokenPipeError, OSError):
            raise EffectsProcessError(f"{self._name} died (exit code {self._proc.exitcode})") from None
        reply = self._receive()
        if isinstance(reply, str):
            raise EffectsProcessError(reply)
        return reply

    def stop(self) -> None:
        """End the child now, mid-pass if need be (shutdown): a thread waiting for a reply gets
        EffectsProcessError at once, and no later call starts a new child."""
        with self._lock:
            self._stopped = True
            if self._proc.is_alive():
                self._proc.terminate()

    def close(self, timeout: float = 5.0) -> None:
        """Close the pipe, so the child returns; kill it if it has not within ``timeout`` seconds (at
        nice 19 on a saturated machine it may get too little CPU even to exit)."""
        self._conn.close()                             # the child sees EOF and returns
        self._proc.join(timeout=timeout)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join()


class EffectsProcess(_Child):
    """``predict(history)`` like :meth:`Predictor.predict` with effects, computed in a child process."""

    def __init__(self, model, threads: int = 1, niceness: int = LOWEST_NICENESS, estimator: str = "model"):
        """``niceness`` 19, the lowest priority: the pass takes only CPU the parent process leaves;
        ``estimator``: the Predictor's (model/predictor.py)."""
        super().__init__(_serve_effects, (str(model), threads, niceness, estimator), "effects process")

    def predict(self, history, effects: bool = True, prior=None) -> Prediction:
        from ..model.predictor import Prediction
        if not effects:
            raise ValueError("EffectsProcess only computes effects; use the Predictor for forecasts")
        return Prediction(*self._call(("predict", history, prior)))

    def head_effects(self, encoded, prior=None):
        """:meth:`Predictor.head_effects` in the child: only the head runs there, on the encoding of the
        parent's forecast pass (a few hundred kB over the pipe against the encoder's pass again)."""
        return self._call(("head", encoded, prior))


class PriorProcess(_Child):
    """``prior(history)`` like :meth:`Predictor.rollout_prior`, for a head reading the prior ``settings``
    (sim/prior.PriorSettings, Forecaster.prior_settings), computed in a child process (no model loaded
    there)."""

    def __init__(self, settings, threads: int = 1, niceness: int = LOWEST_NICENESS):
        super().__init__(_serve_prior, (settings, threads, niceness), "prior process")

    def prior(self, history) -> np.ndarray:
        return self._call(history)
