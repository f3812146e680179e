"""Simulation constants of the paper's ORCA crowd (docs/reference.md, "The simulator")."""
from __future__ import annotations

from dataclasses import dataclass

from ..constants import FRAME_DT

ORCA_DT = 0.02   # s, one ORCA step (50 Hz)


@dataclass(frozen=True)
class SimParams:
    dt: float = ORCA_DT
    steps_per_frame: int = round(FRAME_DT / ORCA_DT)   # ORCA steps per sampled frame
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
