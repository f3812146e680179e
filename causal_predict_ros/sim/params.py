"""Simulation constants of the paper's ORCA crowd (REFERENCE.md, "Reference simulator")."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SimParams:
    dt: float = 0.02                 # s, one ORCA step (50 Hz)
    steps_per_frame: int = 20        # one sampled frame every 0.4 s
    neighbor_dist: float = 5.0       # m
    max_neighbors: int = 10
    time_horizon: float = 2.0        # s
    radius: float = 0.3              # m
    max_speed: float = 1.0           # m/s
    slowdown_dist: float = 1.0       # m: closer than this, the preferred velocity is the raw displacement
    fov_deg: float = 210.0           # field of view, centred on the current velocity
    near_radius: float = 0.5         # m (0.1 x neighbor_dist): visible whatever the direction
    visibility_window: int = 80      # steps (1.6 s) a seen neighbour keeps counting
    visibility: bool = True          # False: plain RVO2 (nearest neighbours, no field of view)

    @property
    def frame_dt(self) -> float:
        return self.dt * self.steps_per_frame


OBS_FRAMES = 8      # observed frames (1..8)
PRED_FRAMES = 12    # predicted frames (9..20)
N_FRAMES = OBS_FRAMES + PRED_FRAMES

# Category codes shared by datasets, topics and metrics (SPEC.md: /crowd/causal_effects).
NON_CAUSAL, AMBIGUOUS, DIRECT_CAUSAL, INDIRECT_CAUSAL = 0, 1, 2, 3
NO_LABEL = 255          # the agent itself, or an empty slot
NON_CAUSAL_MAX = 0.02   # m: effect at or below this is non-causal
CAUSAL_MIN = 0.1        # m: effect at or above this is causal
