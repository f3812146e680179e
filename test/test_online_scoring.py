"""Scoring a live run by stamps: forecasts against later tracks, constant velocity, online ACE."""
import numpy as np

from causal_predict_ros.evaluation.online import OnlineScorer


def _walk(t):
    return np.array([[t, 0.0], [0.0, 2.0 * t]])          # two walkers, 1 and 2 m/s


def test_perfect_forecasts_score_zero_and_a_bias_scores_its_size():
    s = OnlineScorer()
    for k in range(120):                                  # 12 s at 10 Hz
        t = 100.0 + 0.1 * k
        s.add_tracks(t, [1, 2], _walk(t))
        if k % 4 == 0:
            steps = t + 0.4 * np.arange(1, 13)
            s.add_forecasts(t, {1: np.stack([steps, np.full(12, 0.5)], -1),      # 0.5 m to the side
                                2: np.stack([np.zeros(12), 2.0 * steps], -1)})   # exact
    r = s.summary()
    assert r["scored"] == 34     # 17 forecasts with a complete future and a frame 0.4 s before, 2 agents
    assert abs(r["ade"] - 0.25) < 1e-6 and r["cv_ade"] < 1e-6   # mean of 0.5 and 0; CV is exact here


def test_online_ace_pairs_estimates_with_truth_of_the_same_stamp():
    s = OnlineScorer()
    s.add_effects(5.0, {(1, 2): (0.3, 2), (2, 1): (0.0, 0)})
    s.add_truth(5.0, {(1, 2): (0.5, 2), (2, 1): (0.01, 0)})
    s.add_truth(5.4, {(1, 2): (9.0, 2)})                   # no estimate at this stamp: not scored
    r = s.summary()
    assert r["effect_pairs"] == 2
    assert abs(r["ace"] - 0.105) < 1e-9 and abs(r["ace_dc"] - 0.2) < 1e-9 and abs(r["ace_nc"] - 0.01) < 1e-9
