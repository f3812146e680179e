"""Track histories resampled by stamp, id association, the visibility rule on tracks, online categories."""
import numpy as np
import pytest

from causal_predict_ros.io import crowd as tables
from causal_predict_ros.sim import scenarios
from causal_predict_ros.sim.engine import Crowd, rollout
from causal_predict_ros.sim.params import SimParams
from causal_predict_ros.sim.visibility import neighbour_sets
from causal_predict_ros.tracking.history import Associator, FrameError, TrackHistory


def _feed(h, times, ids_at, pos_at):
    for t in times:
        h.update(t, ids_at(t), pos_at(t))


def test_resampling_interpolates_irregular_stamps_onto_the_grid():
    h = TrackHistory()
    rng = np.random.default_rng(0)
    times = np.cumsum(rng.uniform(0.05, 0.15, 60))          # jittery 10 Hz
    _feed(h, times, lambda t: [5], lambda t: [[1.0 * t, 2.0 - 0.5 * t]])
    ids, hist = h.window()
    grid = times[-1] - 0.4 * np.arange(7, -1, -1)
    assert ids.tolist() == [5]
    np.testing.assert_allclose(hist[0, :, 0], grid, atol=1e-9)
    np.testing.assert_allclose(hist[0, :, 1], 2.0 - 0.5 * grid, atol=1e-9)


def test_short_gaps_are_bridged_long_gaps_and_unobserved_past_are_nan():
    h = TrackHistory(max_gap=1.0)
    present = lambda t: [1, 2] if not (0.5 < t < 1.0 or 1.5 < t < 2.9) else [1]  # noqa: E731
    _feed(h, np.round(np.arange(0, 3.3, 0.1), 6), present, lambda t: [[t, 0.0], [0.0, t]][:len(present(t))])
    ids, hist = h.window()
    agent2 = hist[ids.tolist().index(2)]
    grid = 3.2 - 0.4 * np.arange(7, -1, -1)                  # 0.4 .. 3.2
    inside_long_gap = (grid > 1.5) & (grid < 2.9)
    assert np.isnan(agent2[inside_long_gap]).all()
    np.testing.assert_allclose(agent2[~inside_long_gap, 1], grid[~inside_long_gap], atol=1e-9)


def test_a_track_that_vanishes_for_long_starts_afresh_and_reused_ids_do_too():
    h = TrackHistory(forget_after=2.0)
    _feed(h, np.arange(0, 3.0, 0.1), lambda t: [7], lambda t: [[t, 0.0]])
    for k, t in enumerate(np.arange(6.0, 6.35, 0.1)):       # someone else, 3 s later
        if k < 2:                                            # far ahead: stray until the next frames confirm
            with pytest.raises(FrameError, match="far ahead"):
                h.update(t, [7], [[100.0, t]])
        else:
            h.update(t, [7], [[100.0, t]])
    _, hist = h.window()
    assert np.isfinite(hist[0, -1]).all() and np.isnan(hist[0, :-1]).all()
    assert np.nanmax(np.abs(hist[0, :, 0] - 100.0)) < 1e-9


def test_time_jumping_back_resets_and_small_steps_back_are_refused():
    h = TrackHistory(reset_jump=1.0)
    _feed(h, np.arange(0, 5.0, 0.1), lambda t: [1], lambda t: [[t, 0.0]])
    newest = h.newest
    with pytest.raises(FrameError, match="not after"):
        h.update(newest - 0.3, [1], [[0.0, 0.0]])
    assert h.newest == newest and h.resets == 0
    for k, t in enumerate((0.0, 0.1)):                       # the bag looped: unconfirmed at first
        with pytest.raises(FrameError, match="far before"):
            h.update(t, [1], [[9.0, 9.0 + k]])
        assert h.newest == newest and h.resets == 0
    h.update(0.2, [1], [[9.0, 9.2]])                         # the third frame in a row confirms it
    ids, hist = h.window()
    assert h.resets == 1 and h.newest == 0.2
    assert np.isnan(hist[0, :-1]).all() and hist[0, -1].tolist() == [9.0, 9.2]


@pytest.mark.parametrize("ids, pos, message", [
    ([1, 1], [[0, 0], [1, 1]], "duplicate ids"),
    ([1, 2], [[0, 0], [np.nan, 1]], "non-finite"),
    ([1, 2], [[0, 0]], "positions must be"),
])
def test_bad_frames_are_refused_without_changing_anything(ids, pos, message):
    h = TrackHistory()
    h.update(0.0, [3], [[0.0, 0.0]])
    with pytest.raises(FrameError, match=message):
        h.update(0.1, ids, pos)
    assert h.newest == 0.0 and h.ids().tolist() == [3]


def test_empty_frames_give_an_empty_window():
    h = TrackHistory()
    h.update(0.0, [], np.zeros((0, 2)))
    ids, hist = h.window()
    assert ids.shape == (0,) and hist.shape == (0, 8, 2)


def test_associator_keeps_ids_of_walkers_and_gives_new_ones_to_newcomers():
    a = Associator(gate=1.0)
    first = a.assign(0.0, [[0, 0], [3, 0]])
    second = a.assign(0.1, [[3.1, 0], [0.1, 0], [9, 9]])      # shuffled, plus a newcomer
    third = a.assign(0.2, [[0.2, 0], [3.2, 0]])
    assert second[0] == first[1] and second[1] == first[0] and second[2] not in first
    assert third.tolist() == first.tolist()


def test_visibility_rule_on_tracks_matches_the_simulator():
    crowd = Crowd.from_arrays(*scenarios.sample_batch("open_area", 20, np.random.default_rng(3)))
    traj, nbrs = rollout(crowd, 8, SimParams())
    agree = []
    for s in range(20):
        m = crowd.present[s]
        agree.append((neighbour_sets(traj[s][m]) == nbrs[s][m][:, :, m]).mean())
    # The kernel applies the rule every 0.02 s, tracks only give 0.4 s frames.
    assert np.mean(agree) > 0.97


@pytest.mark.parametrize("n", [0, 1, 3])
def test_online_prediction_with_few_agents(n):
    from causal_predict_ros import Predictor
    from causal_predict_ros.tracking.online import OnlinePredictor
    online = OnlinePredictor(Predictor.load("synthetic_ranking"))
    for k in range(10):
        window = online.add(0.1 * k, np.arange(n), np.stack([np.arange(n) * 2.0, np.full(n, 0.1 * k)], -1))
    out = online.predict(window)
    assert out.forecasts.shape == (n, 12, 2) and out.effects.shape == (n, n) and out.category.shape == (n, n)
    assert np.isfinite(out.forecasts).all()


def test_effects_on_an_agent_seen_once_are_left_out():
    from causal_predict_ros import Predictor
    from causal_predict_ros.tracking.online import OnlinePredictor
    online = OnlinePredictor(Predictor.load("synthetic_ranking"))
    for k in range(10):
        online.add(0.4 * k, np.arange(3), np.stack([np.arange(3) * 2.0, np.full(3, 0.5 * k)], -1))
    out = online.predict(online.add(4.0, np.arange(4), np.array([[0.0, 5.0], [2.0, 5.0], [4.0, 5.0], [1.0, 6.0]])))
    assert np.isnan(out.effects[3]).all()                       # the newcomer: no effects on it
    assert np.isfinite(out.effects[:3, 3]).all()                # its effects on the others stay
    assert np.isfinite(out.forecasts[3]).all()                  # and it is still forecast
    assert not (tables.effect_columns(out.ids, out.positions, out.effects, out.category)["agent_id"] == 3).any()
