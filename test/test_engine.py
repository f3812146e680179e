"""The ORCA engine against the C++ RVO2 library, and the visibility rules."""
import numpy as np
import pytest

from causal_predict_ros.sim import rvo2_reference
from causal_predict_ros.sim.engine import Crowd, rollout
from causal_predict_ros.sim.params import SimParams
from causal_predict_ros.sim.scenarios import sample_batch

PLAIN = SimParams(visibility=False)


def _open_area(n, seed):
    pos, vel, goal, present, leader = sample_batch("open_area", n, np.random.default_rng(seed))
    # RVO2 stores float32: start both engines from the same representable values.
    f32 = lambda a: a.astype(np.float32).astype(np.float64)  # noqa: E731
    return f32(pos), f32(vel), f32(goal), present, leader


def test_matches_rvo2_on_open_area_scenes():
    pytest.importorskip("pyrvo")
    pos, vel, goal, present, leader = _open_area(30, seed=7)
    ours, _ = rollout(Crowd.from_arrays(pos, vel, goal, present, leader), 20, PLAIN)
    # ORCA's discrete choices (which leg of a velocity obstacle, which line fails first) make some
    # head-on scenes chaotic: there, RVO2's float32 round-off alone sends the runs apart. Measure each
    # scene's sensitivity with nudges of the size of that round-off: 10 um on start positions, and
    # 0.1 mm on goals, which tilts preferred velocities by about the drift that float32 position
    # updates accumulate (up to half an ulp, ~2e-7 m, per step).
    rng = np.random.default_rng(0)
    chaos = np.zeros(len(pos))
    for _ in range(32):
        nudged, _ = rollout(Crowd.from_arrays(pos + rng.normal(0, 1e-5, pos.shape), vel,
                                            goal + rng.normal(0, 1e-4, goal.shape), present, leader),
                            20, PLAIN)
        chaos = np.maximum(chaos, np.nanmax(np.linalg.norm(nudged - ours, axis=-1), axis=(1, 2)))
    deviation = np.array([
        np.nanmax(np.linalg.norm(rvo2_reference.rollout_rvo2(pos[s], vel[s], goal[s], present[s], leader[s],
                                                             20, PLAIN) - ours[s], axis=-1))
        for s in range(len(pos))])
    stable = chaos < 0.01
    assert stable.mean() >= 0.4, f"too few numerically stable scenes: {stable.sum()} of {len(pos)}"
    assert deviation[stable].max() < 0.01, f"stable scenes deviate up to {deviation[stable].max():.4f} m"
    assert np.median(deviation) < 1e-3
    assert (deviation < 0.01).mean() >= 0.75


def test_followers_follow_in_both_engines():
    pytest.importorskip("pyrvo")
    positions, goals = [[0.0, 0.0], [-1.2, 0.3]], [[8.0, 0.0], [0.0, 0.0]]
    crowd = Crowd.from_arrays(np.array([positions]), np.array([[[1.0, 0], [1.0, 0]]]), np.array([goals]),
                              np.ones((1, 2), bool), np.array([[-1, 0]]))
    ours, _ = rollout(crowd, 20, PLAIN)
    ref = rvo2_reference.rollout_rvo2(np.array(positions), np.array([[1.0, 0], [1.0, 0]]), np.array(goals),
                                      np.ones(2, bool), np.array([-1, 0]), 20, PLAIN)
    assert np.nanmax(np.abs(ours[0] - ref)) < 0.01
    # The follower stays behind its leader instead of walking to its own initial goal.
    assert np.linalg.norm(ours[0, 1, -1] - ours[0, 0, -1]) < 2.0
    assert ours[0, 1, -1, 0] > 4.0


def _every_step(n_frames):
    """Visibility on, a frame (and a neighbour set) at every 0.02 s step."""
    return SimParams(steps_per_frame=1), n_frames


def test_agent_behind_is_not_seen_but_sees(crowd_factory):
    p, n = _every_step(1)
    crowd = crowd_factory([[0, 0], [-2, 0]], [[10, 0], [8, 0]])
    _, nb = rollout(crowd, n, p)
    assert not nb[0, 0, 0, 1]      # agent 1 walks 2 m behind agent 0: out of its field of view
    assert nb[0, 1, 0, 0]          # but agent 1 sees agent 0 ahead


def test_field_of_view_is_210_degrees(crowd_factory):
    p, n = _every_step(1)
    angles = np.deg2rad([100, 110, -100, -110, 180])     # from agent 0's heading (+x)
    others = [[2 * np.cos(a), 2 * np.sin(a)] for a in angles]
    crowd = crowd_factory([[0, 0]] + others, [[10, 0]] + others, velocities=[[1, 0]] + [[0, 0]] * 5)
    _, nb = rollout(crowd, n, p)
    assert nb[0, 0, 0, 1:].tolist() == [True, False, True, False, False]


def test_close_neighbour_is_seen_whatever_the_direction(crowd_factory):
    p, n = _every_step(1)
    crowd = crowd_factory([[0, 0], [-0.45, 0]], [[10, 0], [-0.45, 0]], velocities=[[1, 0], [0, 0]])
    _, nb = rollout(crowd, n, p)
    assert nb[0, 0, 0, 1]


def test_visibility_window_keeps_a_neighbour_for_1_6_s(crowd_factory):
    # Agent 1 stands 1 m to the side of agent 0's path; agent 0 walks past it at 1 m/s.
    p, n = _every_step(300)
    crowd = crowd_factory([[0, 0], [1.0, 1.0]], [[20, 0], [1.0, 1.0]], velocities=[[1, 0], [0, 0]])
    traj, nb = rollout(crowd, n, p)
    rel = traj[0, 1] - traj[0, 0]
    behind = np.degrees(np.arctan2(rel[:, 1], rel[:, 0])) > 105
    last_seen = np.flatnonzero(~behind)[-1]          # last frame with agent 1 in the field of view
    assert nb[0, 0, last_seen, 1]
    assert nb[0, 0, last_seen + 50, 1]               # seen 1 s ago: still a neighbour
    assert not nb[0, 0, last_seen + 100, 1]          # seen 2 s ago: no longer
    assert np.linalg.norm(rel[last_seen + 100]) < 5.0  # (still within range: the window decided)


def test_only_the_nearest_ten_count(crowd_factory):
    p, n = _every_step(1)
    others = [[1.0 + 0.3 * k, 3.0 if k % 2 else -3.0] for k in range(12)]
    crowd = crowd_factory([[0, 0]] + others, [[10, 0]] + others, velocities=[[1, 0]] + [[0, 0]] * 12)
    traj, nb = rollout(crowd, n, p)
    dist = np.linalg.norm(traj[0, 1:, 0] - traj[0, 0, 0], axis=-1)
    nearest = set(np.argsort(dist)[:10] + 1)
    assert set(np.flatnonzero(nb[0, 0, 0])) == nearest


def test_out_of_range_is_not_a_neighbour(crowd_factory):
    p, n = _every_step(1)
    crowd = crowd_factory([[0, 0], [5.2, 0]], [[10, 0], [5.2, 0]], velocities=[[1, 0], [0, 0]])
    _, nb = rollout(crowd, n, p)
    assert not nb[0, 0, 0, 1]


def test_agent_at_goal_stops(crowd_factory):
    crowd = crowd_factory([[0, 0]], [[2.0, 0]])
    traj, _ = rollout(crowd, 20, SimParams())
    assert np.linalg.norm(traj[0, 0, -1] - [2.0, 0]) < 0.3
    assert np.allclose(traj[0, 0, -1], traj[0, 0, -2])


def test_empty_slots_stay_nan_and_ignored():
    pos = np.array([[[0, 0], [1, 0], [0, 0]]], float)
    goal = np.array([[[5, 0], [-5, 0], [0, 0]]], float)
    present = np.array([[True, True, False]])
    crowd = Crowd.from_arrays(pos, np.zeros_like(pos), goal, present)
    traj, nb = rollout(crowd, 3, SimParams())
    assert np.isnan(traj[0, 2]).all()
    assert not nb[0, :, :, 2].any() and not nb[0, 2].any()
