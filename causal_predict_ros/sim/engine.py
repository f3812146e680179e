"""Batched ORCA crowd with the paper's visibility constraint.

A :class:`Crowd` holds B independent scenes of N agent slots as arrays; :func:`rollout` advances all of
them (every scene, agent and counterfactual variant) together, through the compiled kernel.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from . import kernel
from .params import SimParams

NEVER = -(2 ** 40)  # "last seen" step of a pair that was never seen


@dataclass
class Crowd:
    """State of B scenes x N agent slots. Empty or removed slots have ``present`` False."""
    pos: np.ndarray        # (B, N, 2) float64
    vel: np.ndarray        # (B, N, 2)
    goal: np.ndarray       # (B, N, 2); a follower's goal tracks its leader
    present: np.ndarray    # (B, N) bool
    leader: np.ndarray     # (B, N) int64, -1 for none
    last_seen: np.ndarray  # (B, N, N) int64, step at which i last saw j
    step_count: int = 0

    @classmethod
    def from_arrays(cls, positions, velocities, goals, present, leader=None) -> Crowd:
        present = np.array(present, dtype=bool)
        B, N = present.shape
        slot = present[..., None]

        def clean(a):
            return np.ascontiguousarray(np.where(slot, np.asarray(a, dtype=np.float64), 0.0))
        leader = np.full((B, N), -1, np.int64) if leader is None else np.array(leader, dtype=np.int64)
        return cls(pos=clean(positions), vel=clean(velocities), goal=clean(goals), present=present,
                   leader=np.where(present, leader, -1), last_seen=np.full((B, N, N), NEVER, np.int64))

    @property
    def shape(self) -> tuple[int, int]:
        return self.present.shape

    def copy(self) -> Crowd:
        return replace(self, **{f.name: getattr(self, f.name).copy()
                                for f in fields(self) if isinstance(getattr(self, f.name), np.ndarray)})

    def take(self, scene_index: np.ndarray) -> Crowd:
        """A new crowd made of the given scenes (repeats allowed): the counterfactual batch."""
        return replace(self, **{f.name: getattr(self, f.name)[scene_index]
                                for f in fields(self) if isinstance(getattr(self, f.name), np.ndarray)})

    def remove(self, agent: np.ndarray) -> None:
        """Remove agent[b] from scene b (agent < 0: remove nobody). Its followers keep its goal."""
        b = np.flatnonzero(agent >= 0)
        j = agent[b]
        orphans = self.leader[b] == j[:, None]
        self.goal[b] = np.where(orphans[..., None], self.goal[b, j][:, None], self.goal[b])
        self.leader[b] = np.where(orphans, -1, self.leader[b])
        self.present[b, j] = False
        self.pos[b, j] = 0.0
        self.vel[b, j] = 0.0


def rollout(crowd: Crowd, n_frames: int, p: SimParams, record_neighbours: bool = True):
    """Run n_frames sampled frames in place. Returns trajectories (B, N, F, 2) and neighbours (B, N, F, N).

    neighbours[b, i, f, j]: j is in i's neighbour set computed from the state at frame f (the set i
    uses for its next step); None when not recorded. Empty slots are NaN in trajectories.
    """
    B, N = crowd.shape
    traj = np.full((B, N, n_frames, 2), np.nan)
    nbrs = np.zeros((B, N, n_frames if record_neighbours else 0, N), dtype=bool)
    cos_half = float(np.cos(np.deg2rad(p.fov_deg / 2.0)))
    kernel.rollout_kernel(crowd.pos, crowd.vel, crowd.goal, crowd.present, crowd.leader, crowd.last_seen,
                          crowd.step_count, n_frames, p.steps_per_frame, p.dt, p.neighbor_dist,
                          p.max_neighbors, p.time_horizon, p.radius, p.max_speed, p.slowdown_dist,
                          cos_half, p.near_radius, p.visibility_window, p.visibility, traj, nbrs,
                          record_neighbours)
    crowd.step_count += n_frames * p.steps_per_frame
    return traj, (nbrs if record_neighbours else None)
