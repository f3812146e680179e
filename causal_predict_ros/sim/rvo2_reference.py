"""The same crowds driven by the C++ RVO2 library (PyPI ``pyrvo``), one scene at a time.

The reference for correctness tests (visibility off, our engine must match it) and for the labelling
speed benchmark. pyrvo is optional: :func:`available` says whether it imports.
"""
from __future__ import annotations

import math

import numpy as np

from .params import SimParams


def available() -> bool:
    try:
        import pyrvo  # noqa: F401
    except ImportError:
        return False
    return True


def rollout_rvo2(pos, vel, goal, present, leader, n_frames: int, p: SimParams) -> np.ndarray:
    """One scene (N slots) for n_frames frames. Returns trajectories (N, F, 2), NaN for empty slots."""
    import pyrvo

    slots = np.flatnonzero(present)
    sim = pyrvo.RVOSimulator()
    sim.set_time_step(p.dt)
    for i in slots:
        sim.add_agent((float(pos[i, 0]), float(pos[i, 1])), p.neighbor_dist, p.max_neighbors,
                      p.time_horizon, p.time_horizon, p.radius, p.max_speed,
                      (float(vel[i, 0]), float(vel[i, 1])))
    agent_of = {int(s): k for k, s in enumerate(slots)}
    goals = [tuple(map(float, goal[s])) for s in slots]
    leaders = [agent_of.get(int(leader[s]), -1) for s in slots]
    for k, s in enumerate(slots):
        if leader[s] >= 0 and leaders[k] < 0:          # leader removed: walk to its goal
            goals[k] = tuple(map(float, goal[leader[s]]))
    n = len(slots)
    traj = np.full((len(present), n_frames, 2), np.nan)
    for f in range(n_frames):
        for _ in range(p.steps_per_frame):
            here = [sim.get_agent_position(k).to_tuple() for k in range(n)]
            for k in range(n):
                if leaders[k] >= 0:
                    goals[k] = here[leaders[k]]
                gx, gy = goals[k][0] - here[k][0], goals[k][1] - here[k][1]
                dist = math.hypot(gx, gy)
                if dist > p.slowdown_dist:
                    gx, gy = gx / dist * p.max_speed, gy / dist * p.max_speed
                sim.set_agent_max_speed(k, 0.0 if dist < p.radius else p.max_speed)
                sim.set_agent_pref_velocity(k, (gx, gy))
            sim.do_step()
        traj[slots, f] = [sim.get_agent_position(k).to_tuple() for k in range(n)]
    return traj
