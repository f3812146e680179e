"""The node's newest rollout prior, kept by track id (tracking/prior_cache.py), and the online path with it."""
import numpy as np
import pytest

from causal_predict_ros.tracking.prior_cache import PriorCache


def test_lookup_maps_the_prior_onto_the_frames_agents_by_id():
    cache = PriorCache(max_age=1.0)
    assert cache.lookup(0.0, [1, 2]) is None and not cache.holds()  # nothing stored yet
    values = np.arange(3 * 3 * 2, dtype=np.float32).reshape(3, 3, 2)
    cache.store(10.0, [30, 10, 20], values, resets=2)
    got = cache.lookup(10.5, [20, 40, 30], resets=2)               # 40 is new, 10 has gone
    assert got is not None and got.age == pytest.approx(0.5)
    np.testing.assert_array_equal(got.known, [True, False, True])
    np.testing.assert_array_equal(got.values[0, 2], values[2, 0])   # (20, 30) was stored at [2, 0]
    np.testing.assert_array_equal(got.values[2, 0], values[0, 2])
    np.testing.assert_array_equal(got.values[1], 0.0)
    np.testing.assert_array_equal(got.values[:, 1], 0.0)
    assert cache.lookup(11.01, [20], resets=2) is None              # too old, but one is held (the node
    assert cache.holds(resets=2) and not cache.holds(resets=3)      # then skips the frame's effects)
    assert cache.lookup(9.9, [20], resets=2).age == pytest.approx(-0.1)   # from a newer frame: as good
    assert cache.lookup(8.9, [20], resets=2) is None
    assert cache.lookup(10.5, [20], resets=3) is None               # the histories were reset since
    assert cache.lookup(10.2, [], resets=2).values.shape == (0, 0, 2)


def test_a_prior_of_the_wrong_shape_is_refused():
    with pytest.raises(ValueError, match=r"prior must be \(2, 2, guesses\)"):
        PriorCache().store(0.0, [1, 2], np.zeros((2, 3, 1)))


def test_pairs_the_prior_does_not_know_read_who_looks_direct_from_the_frame():
    """Of an agent newer than the prior, the rollout channels stay 0 and the who-looks-direct channel is
    the frame's own (sim/prior.looks_direct); known pairs keep the prior's values; a prior without that
    channel, or with every agent known, is returned as it is."""
    from causal_predict_ros.sim.prior import looks_direct
    from causal_predict_ros.tracking.prior_cache import StalePrior
    t = np.arange(8)[:, None] * np.array([0.4, 0.0])
    history = np.stack([t + [0.0, 0.0], t + [1.0, 0.5], t + [2.0, -0.5], t + [30.0, 0.0]])
    values = np.full((4, 4, 4), 0.25, np.float32)
    known = np.array([True, False, True, True])
    values[1], values[:, 1] = 0.0, 0.0                           # what lookup gives an unknown agent
    got = StalePrior(values, known, 0.4).filled(history)
    direct = looks_direct(history)
    assert direct[0, 1] == 1.0 and direct[1, 2] == 1.0 and direct[3, 1] == 0.0    # the far one sees nobody
    np.testing.assert_array_equal(got[1, :, 3], direct[1])
    np.testing.assert_array_equal(got[:, 1, 3], direct[:, 1])
    np.testing.assert_array_equal(got[1, :, :3], 0.0)
    np.testing.assert_array_equal(got[np.ix_(known, known)], values[np.ix_(known, known)])
    np.testing.assert_array_equal(values[1], 0.0)                # the stored prior is not changed
    np.testing.assert_array_equal(StalePrior(values[..., :3], known, 0.4).filled(history), values[..., :3])
    everyone = StalePrior(values, np.ones(4, bool), 0.4)
    assert everyone.filled(history) is everyone.values


def _walk(online, until: float, ids, start):
    window = None
    for k in range(int(round(until / 0.1)) + 1):
        t = 0.1 * k
        window = online.add(t, ids, start + np.c_[np.full(len(ids), 0.5 * t), np.zeros(len(ids))])
    return window


def test_the_online_path_with_a_stale_prior_and_its_unknown_agents():
    """effects_of (the node: the head on the forecast pass's encoding) equals predict with the same prior;
    an agent the prior has not seen gets no effects, on it or of it; with the window's own prior, the
    numbers of the pass that computes it."""
    from causal_predict_ros import Predictor
    from causal_predict_ros.tracking.online import OnlinePredictor
    predictor = Predictor.load("synthetic_effect_head")
    online = OnlinePredictor(predictor)
    ids = np.arange(5)
    start = np.c_[np.arange(5) * 1.5, (np.arange(5) % 2) * 1.2]
    old = _walk(online, 3.0, ids[:4], start[:4])
    cache = PriorCache()
    rows = online.effect_agents(old)
    cache.store(old.stamp, old.ids[rows], predictor.rollout_prior(old.history[rows]), old.resets)
    for t in (3.1, 3.2):
        window = online.add(t, ids, start + np.c_[np.full(5, 0.5 * t), np.zeros(5)])
    prior = cache.lookup(window.stamp, window.ids, window.resets)
    assert prior is not None and prior.known.tolist() == [True, True, True, True, False]
    want = online.predict(window, prior)
    forecast, encoded = online.forecast_encoded(window)
    got = online.effects_of(window, forecast, encoded, prior)
    np.testing.assert_array_equal(got.effects, want.effects)
    np.testing.assert_array_equal(got.category, want.category)
    np.testing.assert_array_equal(got.forecasts, online.forecast(window).forecasts)
    assert np.isnan(got.effects[4]).all() and np.isnan(got.effects[:, 4]).all()
    off = ~np.eye(4, dtype=bool)
    assert np.isfinite(got.effects[:4, :4][off]).all()
    head = predictor.head_effects(encoded, prior.filled(window.history))   # the new agent's channel filled
    np.testing.assert_array_equal(got.effects[:4, :4][off], head[:4, :4][off])
    fresh = PriorCache()
    fresh.store(window.stamp, window.ids, predictor.rollout_prior(window.history))
    np.testing.assert_allclose(online.effects_of(window, forecast, encoded, fresh.lookup(window.stamp, window.ids))
                               .effects, online.predict(window).effects, atol=1e-6)
    # No prior recent enough: the whole pass, which computes its own.
    np.testing.assert_array_equal(online.effects_of(window, forecast, encoded, None).effects,
                                  online.predict(window).effects)


def test_effects_of_a_window_beyond_max_effect_agents_or_empty_runs_the_whole_pass():
    from causal_predict_ros import Predictor
    from causal_predict_ros.tracking.online import Limits, OnlinePredictor, Window
    predictor = Predictor.load("synthetic_effect_head")
    online = OnlinePredictor(predictor, limits=Limits(max_effect_agents=3))
    ids = np.arange(5)
    window = _walk(online, 3.2, ids, np.c_[np.arange(5) * 1.5, (np.arange(5) % 2) * 1.2])
    cache = PriorCache()
    cache.store(window.stamp, window.ids, predictor.rollout_prior(window.history), window.resets)
    prior = cache.lookup(window.stamp, window.ids, window.resets)
    forecast, encoded = online.forecast_encoded(window)
    got = online.effects_of(window, forecast, encoded, prior)
    want = online.predict(window, prior)
    np.testing.assert_array_equal(got.effects, want.effects)
    assert np.isfinite(got.effects).sum() == 3 * 2                  # the three nearest the centre only
    empty = Window(0.0, np.zeros(0, np.int64), np.zeros((0, 8, 2)), np.zeros(2))
    forecast, encoded = online.forecast_encoded(empty)
    assert encoded is None
    out = online.effects_of(empty, forecast, encoded, _empty_prior(predictor.model.cfg.effect_prior))
    assert out.effects.shape == (0, 0) and out.forecasts.shape == (0, 12, 2)


def _empty_prior(guesses):
    from causal_predict_ros.tracking.prior_cache import StalePrior
    return StalePrior(np.zeros((0, 0, guesses), np.float32), np.zeros(0, bool), 0.0)


def test_an_encoding_pickles_as_plain_arrays_and_back():
    import pickle

    import torch

    from causal_predict_ros import Predictor
    predictor = Predictor.load("synthetic_effect_head")
    history = np.cumsum(np.random.default_rng(5).normal(0, 0.3, (4, 8, 2)), axis=1)
    _, encoded = predictor.forecast_encoded(history)
    again = pickle.loads(pickle.dumps(encoded))
    for name in ("mu", "memory", "pairs", "valid"):
        assert isinstance(getattr(again, name), torch.Tensor)
        torch.testing.assert_close(getattr(again, name), getattr(encoded, name), rtol=0, atol=0)
    prior = predictor.rollout_prior(history)
    np.testing.assert_array_equal(predictor.head_effects(again, prior), predictor.head_effects(encoded, prior))
