"""The effects pass (every neighbour's effect) in a process of its own, at a lower CPU priority.

In a thread beside the forecasts it would share the interpreter lock with them, and a thread at a
lower priority that holds the lock stalls every other thread of the node: a removal pass makes
thousands of small calls, so that happens all the time. A process shares neither; it is loaded once,
takes one history at a time over a pipe, and ends when its parent closes the pipe or dies.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import traceback

from ..errors import CausalPredictError, EffectsProcessError
from ..model.predictor import Prediction


def _serve(model: str, threads: int, niceness: int, estimator: str, conn) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)       # Ctrl-C reaches the whole group: the parent decides
    os.nice(niceness)
    import numba

    from ..model import allocator
    from ..model.predictor import Predictor
    allocator.no_primitive_cache()                     # the removal pass's shapes change every call
    # An effect head's rollout prior (numba) on as many threads as torch gets: its default, every core,
    # took the node's forecast p95 from 49 to 82 ms in the 37-agent demo (docs/results.md, "The live demo").
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
    try:
        predictor = Predictor.load(model, threads=threads, estimator=estimator)
    except CausalPredictError as e:                    # reported to the parent, which raises it
        conn.send(f"{type(e).__name__}: {e}")
        return
    except Exception:                                  # a bug: the parent gets its traceback
        conn.send(traceback.format_exc())
        return
    conn.send("ready")
    while True:
        try:
            history = conn.recv()
        except (EOFError, OSError):
            return
        try:
            out = predictor.predict(history, effects=True)
            conn.send((out.forecasts, out.effects))
        except Exception:                              # the parent logs it with this traceback and goes on
            conn.send(traceback.format_exc())


class EffectsProcess:
    """``predict(history)`` like :meth:`Predictor.predict` with effects, computed in a child process.

    A child found dead (killed, out of memory) is started anew before the next pass (``restarts``
    counts them); a pass that it dies in raises EffectsProcessError."""

    def __init__(self, model, threads: int = 1, niceness: int = 19, estimator: str = "model"):
        """``niceness`` 19, the lowest priority: the pass takes only CPU the parent process leaves;
        ``estimator``: the Predictor's (model/predictor.py)."""
        self._args = (str(model), threads, niceness, estimator)
        self.restarts = 0
        self._stopped = False
        self._lock = threading.Lock()       # stop() against a restart in predict()
        self._start()

    def _start(self) -> None:
        ctx = multiprocessing.get_context("spawn")     # no fork of a process with DDS threads
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(*self._args, child), daemon=True,
                                 name="causal-predict-effects")
        self._proc.start()
        child.close()
        reply = self._receive()
        if reply != "ready":
            self.close()
            raise EffectsProcessError(f"effects process could not load the model: {reply}")

    def _receive(self):
        try:
            return self._conn.recv()
        except (EOFError, OSError):
            raise EffectsProcessError(f"effects process died (exit code {self._proc.exitcode})") from None

    def predict(self, history, effects: bool = True) -> Prediction:
        if not effects:
            raise ValueError("EffectsProcess only computes effects; use the Predictor for forecasts")
        with self._lock:
            if self._stopped:
                raise EffectsProcessError("effects process stopped")
            if not self._proc.is_alive():
                self.close()
                self._start()
                self.restarts += 1
        try:
            self._conn.send(history)
        except (BrokenPipeError, OSError):
            raise EffectsProcessError(f"effects process died (exit code {self._proc.exitcode})") from None
        reply = self._receive()
        if isinstance(reply, str):
            raise EffectsProcessError(reply)
        return Prediction(*reply)

    def stop(self) -> None:
        """End the child now, mid-pass if need be (shutdown): a thread waiting in :meth:`predict` gets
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
