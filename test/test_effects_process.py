"""The removal pass in a child process (tracking/effects_process.py): same numbers, clean ends."""
import numpy as np
import pytest

from causal_predict_ros import Predictor
from causal_predict_ros.model.predictor import resolve_model
from causal_predict_ros.tracking.effects_process import EffectsProcess, EffectsProcessError


def test_child_computes_what_the_predictor_computes_and_ends_on_close():
    rng = np.random.default_rng(0)
    history = np.cumsum(rng.normal(0, 0.3, (5, 8, 2)), axis=1)
    history[2, :3] = np.nan
    process = EffectsProcess(resolve_model("synthetic_ranking"), threads=1)
    try:
        got = process.predict(history)
        with pytest.raises(EffectsProcessError, match="history must have shape"):
            process.predict(history[:, :4])                  # an error is reported, the child goes on
        again = process.predict(history)
    finally:
        process.close(timeout=120.0)        # at nice 19 beside busy processes, even exiting takes a while
    want = Predictor.load("synthetic_ranking").predict(history)
    np.testing.assert_allclose(got.forecasts, want.forecasts, atol=1e-6)
    np.testing.assert_allclose(got.effects, want.effects, atol=1e-6)
    np.testing.assert_array_equal(again.effects, got.effects)
    assert not process._proc.is_alive() and process._proc.exitcode == 0


def test_a_model_the_child_cannot_load_is_one_clear_error(tmp_path):
    with pytest.raises(EffectsProcessError, match="effects process could not start: ModelLoadError"):
        EffectsProcess(tmp_path / "missing.pt")


def test_a_dead_child_fails_one_call_and_the_next_starts_a_new_one():
    history = np.cumsum(np.random.default_rng(1).normal(0, 0.3, (4, 8, 2)), axis=1)
    process = EffectsProcess(resolve_model("synthetic_ranking"), threads=1)
    try:
        want = process.predict(history).effects
        process._proc.kill()
        process._proc.join()
        got = process.predict(history).effects                # this call finds it dead and starts anew
        assert process.restarts == 1
        np.testing.assert_array_equal(got, want)
    finally:
        process.close()


@pytest.mark.parametrize("estimator", ["head", "removal"])
def test_the_child_runs_the_estimator_it_is_given(estimator):
    """A model with an effect head, in the child with either estimator: the numbers of a Predictor with
    that estimator, and the two differ (the node's `effect_estimator` reaches the child)."""
    history = np.cumsum(np.random.default_rng(2).normal(0, 0.3, (6, 8, 2)), axis=1)
    process = EffectsProcess(resolve_model("synthetic_effect_head"), threads=1, estimator=estimator)
    try:
        got = process.predict(history).effects
    finally:
        process.close(timeout=120.0)
    want = Predictor.load("synthetic_effect_head", estimator=estimator).predict(history).effects
    other = Predictor.load("synthetic_effect_head", estimator={"head": "removal", "removal": "head"}[estimator])
    np.testing.assert_allclose(got, want, atol=1e-6)
    assert not np.allclose(np.nan_to_num(got), np.nan_to_num(other.predict(history).effects), atol=1e-3)


def test_the_prior_process_computes_the_predictors_rollout_prior():
    from causal_predict_ros.tracking.effects_process import PriorProcess
    history = np.cumsum(np.random.default_rng(3).normal(0, 0.3, (6, 8, 2)), axis=1)
    predictor = Predictor.load("synthetic_effect_head")
    process = PriorProcess(predictor.model.prior_settings())
    try:
        got = process.prior(history)
        with pytest.raises(EffectsProcessError, match="history must have shape"):
            process.prior(history[:, :4])
    finally:
        process.close(timeout=120.0)
    np.testing.assert_array_equal(got, predictor.rollout_prior(history))


def test_the_head_runs_in_the_child_on_the_parents_encoding():
    """The node's order: forecasts in the parent, then only the head in the child, on that pass's
    encoding and a given prior: predict's effects (to float rounding: the child runs one torch thread)."""
    history = np.cumsum(np.random.default_rng(4).normal(0, 0.3, (6, 8, 2)), axis=1)
    predictor = Predictor.load("synthetic_effect_head")
    _, encoded = predictor.forecast_encoded(history)
    prior = predictor.rollout_prior(history)
    process = EffectsProcess(resolve_model("synthetic_effect_head"), threads=1)
    try:
        got = process.head_effects(encoded, prior)
    finally:
        process.close(timeout=120.0)
    np.testing.assert_allclose(got, predictor.predict(history).effects, atol=1e-6)


@pytest.mark.parametrize("child", ["prior", "effects"])
def test_a_child_has_its_rollout_compiled_and_cached_before_it_says_ready(child, tmp_path, monkeypatch):
    """Compiled at the lowest priority beside a busy node, the prior's numba rollout took longer than the
    hostile-input test's stream and its warm-up, and a child stopped before it finished left nothing cached:
    every start of a fresh install then went without effects. A child now compiles it first, at its
    parent's priority, and numba caches it."""
    from causal_predict_ros.tracking.effects_process import PriorProcess
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))      # an empty cache, the child's own
    settings = Predictor.load("synthetic_effect_head").model.prior_settings()
    process = (PriorProcess(settings) if child == "prior"
               else EffectsProcess(resolve_model("synthetic_effect_head"), threads=1))
    process.close(timeout=120.0)                                # stopped before any request
    assert list(tmp_path.rglob("kernel.rollout_kernel-*.nbi")), sorted(p.name for p in tmp_path.rglob("*"))
