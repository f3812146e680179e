"""Counterfactual labels: removal semantics and the category rules of docs/reference.md."""
import numpy as np
import pytest

from causal_predict_ros.constants import AMBIGUOUS, DIRECT_CAUSAL, INDIRECT_CAUSAL, NO_LABEL, NON_CAUSAL
from causal_predict_ros.sim.engine import Crowd, rollout
from causal_predict_ros.sim.labels import categorise, label
from causal_predict_ros.sim.params import SimParams

P = SimParams()


def test_category_thresholds():
    effects = np.array([0.0, 0.02, 0.021, 0.099, 0.1, 0.5, 0.1, np.nan])
    direct = np.array([True, True, True, True, True, True, False, True])
    assert categorise(effects, direct).tolist() == [NON_CAUSAL, NON_CAUSAL, AMBIGUOUS, AMBIGUOUS,
                                                    DIRECT_CAUSAL, DIRECT_CAUSAL, INDIRECT_CAUSAL, NO_LABEL]


def test_far_agent_has_no_effect_and_head_on_agent_is_direct_causal(crowd_factory):
    # Ego walks +x; agent 1 walks head-on toward it; agent 2 is 40 m away.
    crowd = crowd_factory([[-5, 0], [5, 0.1], [0, 40]], [[5, 0], [-5, 0.1], [10, 40]])
    lab = label(crowd, P)
    assert lab.effects[0, 0, 2] == 0.0
    assert lab.category[0, 0, 2] == NON_CAUSAL
    assert lab.effects[0, 0, 1] >= 0.1
    assert lab.direct[0, 0, 1]
    assert lab.category[0, 0, 1] == DIRECT_CAUSAL
    assert np.isnan(lab.effects[0, [0, 1, 2], [0, 1, 2]]).all()
    assert (lab.category[0, [0, 1, 2], [0, 1, 2]] == NO_LABEL).all()


def test_effect_is_mean_future_distance_in_world_frame(crowd_factory):
    crowd = crowd_factory([[-5, 0], [5, 0.1], [-3, 3]], [[5, 0], [-5, 0.1], [3, -3]])
    lab = label(crowd, P)
    for j in (1, 2):
        cf = lab.cf_trajectories[0, j, 0]            # ego's trajectory without agent j
        expected = np.linalg.norm(cf[8:] - lab.trajectories[0, 0, 8:], axis=-1).mean()
        assert lab.effects[0, 0, j] == pytest.approx(expected)
    assert np.isnan(lab.cf_trajectories[0, 1, 1]).all()   # the removed agent has no trajectory


def test_start_removal_changes_the_past_present_removal_keeps_it(crowd_factory):
    crowd = crowd_factory([[-4.5, 0], [4.5, 0.1], [-1, 3]], [[5, 0], [-5, 0.1], [1, -5]])
    start = label(crowd, P, "start")
    present = label(crowd, P, "present")
    assert np.allclose(start.trajectories, present.trajectories)
    # Removing the head-on walker at the start changes the ego's observed past ...
    assert np.abs(start.cf_trajectories[0, 1, 0, :8] - start.trajectories[0, 0, :8]).max() > 0.01
    # ... removing it at the last observed frame keeps the past exactly and changes only the future.
    assert np.array_equal(present.cf_trajectories[0, 1, 0, :8], present.trajectories[0, 0, :8])
    assert present.effects[0, 0, 1] > 0.0
    assert present.effects[0, 0, 1] != pytest.approx(start.effects[0, 0, 1])


def test_labels_leave_the_initial_state_untouched(crowd_factory):
    crowd = crowd_factory([[-3, 0], [3, 0.1]], [[5, 0], [-5, 0.1]])
    before = crowd.copy()
    label(crowd, P, "present")
    assert np.array_equal(before.pos, crowd.pos) and crowd.step_count == 0


def test_follower_whose_leader_is_removed_walks_to_the_leaders_goal(crowd_factory):
    crowd = crowd_factory([[0, 0], [-1.2, 0.2]], [[6, 0], [0, 0]], leader=[-1, 0])
    crowd.remove(np.array([0]))
    assert crowd.leader[0, 1] == -1
    assert np.allclose(crowd.goal[0, 1], [6, 0])
    traj, _ = rollout(crowd, 20, P)
    assert np.linalg.norm(traj[0, 1, -1] - [6, 0]) < 0.5


def test_indirect_agents_are_never_direct_neighbours():
    from causal_predict_ros.sim.dataset import generate_shard
    arrays = generate_shard("density", seed=3, shard=0, n_scenes=6)
    indirect = arrays["category"] == INDIRECT_CAUSAL
    assert indirect.any()
    assert not (indirect & arrays["neighbors"].any(axis=2)).any()
    direct_causal = arrays["category"] == DIRECT_CAUSAL
    assert (arrays["effects"][direct_causal] >= 0.1).all()
    assert (arrays["effects"][arrays["category"] == NON_CAUSAL] <= 0.02).all()


def test_variants_run_in_one_batch_equal_separate_runs(crowd_factory):
    """Batching scenes together must not couple them."""
    a = crowd_factory([[-3, 0], [3, 0.1], [0, 2]], [[5, 0], [-5, 0.1], [0, -5]])
    b = crowd_factory([[0, -3], [0.2, 3]], [[0, 5], [0.2, -5]])
    both = Crowd.from_arrays(np.concatenate([a.pos, np.pad(b.pos, ((0, 0), (0, 1), (0, 0)))]),
                             np.concatenate([a.vel, np.pad(b.vel, ((0, 0), (0, 1), (0, 0)))]),
                             np.concatenate([a.goal, np.pad(b.goal, ((0, 0), (0, 1), (0, 0)))]),
                             np.array([[True, True, True], [True, True, False]]))
    la, lb, lboth = label(a, P), label(b, P), label(both, P)
    assert np.array_equal(lboth.effects[0], la.effects[0], equal_nan=True)
    assert np.array_equal(lboth.effects[1, :2, :2], lb.effects[0], equal_nan=True)
