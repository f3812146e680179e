import gc

import numpy as np
import pytest

from causal_predict_ros.sim.engine import Crowd


def make_crowd(positions, goals, velocities=None, leader=None):
    """One scene from lists of (x, y); initial velocity toward the goal unless given."""
    pos = np.asarray(positions, float)[None]
    goal = np.asarray(goals, float)[None]
    if velocities is None:
        d = goal - pos
        n = np.linalg.norm(d, axis=-1, keepdims=True)
        velocities = np.where(n > 0, d / np.where(n > 0, n, 1), 0.0)
    else:
        velocities = np.asarray(velocities, float)[None]
    present = np.ones(pos.shape[:2], bool)
    lead = None if leader is None else np.asarray(leader, np.int64)[None]
    return Crowd.from_arrays(pos, velocities, goal, present, lead)


@pytest.fixture
def crowd_factory():
    return make_crowd


@pytest.fixture(scope="module")
def probe():
    """A DDS probe node in this process (test/ros_probe.py), for the modules that drive real nodes."""
    import rclpy

    from ros_probe import Probe
    rclpy.init()
    p = Probe()
    # This process publishes and listens for the nodes under test. By these modules the suite's heap is
    # large (a full collection of it took 847 ms: docs/notebook/2026-12-21-ci-stall.md), and a collection
    # holds the probe's threads as long; frozen, a collection walks only what the module makes itself.
    gc.freeze()
    yield p
    gc.unfreeze()
    p.close()
    rclpy.try_shutdown()
