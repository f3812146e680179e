"""A continuous crowd for the simulator node: one scene stepped tick by tick, arrivals and walkers held up replaced.

Agents that reach their goal (or wander far off) are replaced by a walker drawn from a fresh layout of
the same scenario, with a new id, so the crowd never empties. So are walkers held up (under
HELD_UP_DISTANCE in HELD_UP_SECONDS): every fresh density layout sends its walkers through the same
few metres, and without this rule that crowd locks into an ORCA deadlock within a minute and a half
(from 60 s on, 66-96% of its walkers slower than 0.3 m/s over a frame, against 4% in the density
scene sets: docs/notebook/2026-12-22-live-jam.md). :meth:`LiveCrowd.ground_truth` gives
the true effect matrix by removal ``present``: from the current state, one counterfactual rollout per
agent (all in one batch), PRED_FRAMES ahead, compared with the factual rollout (labels.present_removal,
the datasets' rule).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from ..constants import OBS_FRAMES, PRED_FRAMES
from . import scenarios
from .engine import NEVER, Crowd, rollout
from .labels import categorise, present_removal
from .params import SimParams

ARRIVED = 0.6          # m from the goal: the walker is done
WORLD_LIMIT = 30.0     # m from the origin: a walker this far out is replaced too
SPAWN_CLEARANCE = 1.0  # m to every present agent
HELD_UP_SECONDS = 10.0   # a walker that has not moved HELD_UP_DISTANCE in this long is replaced
HELD_UP_DISTANCE = 1.5   # m


@dataclass
class GroundTruth:
    ids: np.ndarray        # (n,) uint32
    positions: np.ndarray  # (n, 2) at the present
    effects: np.ndarray    # (n, n) [i, j] effect of removing j on i, NaN diagonal
    category: np.ndarray   # (n, n) uint8 (constants.py codes)


class LiveCrowd:
    def __init__(self, scenario: str, seed: int, tick: float = 0.1, p: SimParams = SimParams(),
                 warmup: float = 0.0):
        """``warmup``: seconds simulated before the crowd is handed out. The scenario's layout starts every
        walker at once, a transient unlike the steady crowd that arrivals keep up later (on the open area
        the shipped model's ADE is 0.58 m against constant velocity's 0.53 m over the first 30 s, and
        0.44 against 0.51 m over the 250 s after, measured before the held-up rule:
        docs/notebook/probes/live_effects.py --ade)."""
        if scenario not in scenarios.SAMPLERS:
            raise ValueError(f"unknown scenario {scenario!r}; choose one of {', '.join(scenarios.SCENARIOS)}")
        self.scenario, self.p = scenario, p
        self.steps_per_tick = max(1, int(round(tick / p.dt)))
        self.tick = self.steps_per_tick * p.dt
        self.rng = np.random.default_rng(seed)
        pos, vel, goal, present, leader = scenarios.sample_batch(scenario, 1, self.rng)
        self.crowd = Crowd.from_arrays(pos, vel, goal, present, leader)
        n_slots = present.shape[1]
        self.ids = np.zeros(n_slots, np.uint32)
        self.next_id = 1
        for slot in np.flatnonzero(present[0]):
            self.ids[slot] = self._new_id()
        self.time = 0.0
        # Neighbour sets of the last observed window (one per tick), for the direct/indirect rule.
        ticks_per_frame = max(1, int(round(p.frame_dt / self.tick)))
        self.recent_neighbours: deque[np.ndarray] = deque(maxlen=OBS_FRAMES * ticks_per_frame)
        self.replaced = 0
        self.held_up = 0       # walkers taken out for being held up (neither arrived nor strayed)
        self.vacant: set[int] = set()   # slots emptied whose new walker found no free start yet: retried each tick
        # Where each walker was when it last moved HELD_UP_DISTANCE, and when.
        self.anchor, self.anchor_time = self.crowd.pos[0].copy(), np.zeros(n_slots)
        for _ in range(int(round(warmup / self.tick))):
            self.step()

    def _new_id(self) -> int:
        i = self.next_id
        self.next_id = self.next_id % 0xFFFFFFFE + 1      # ids 1 .. 2^32 - 2; 2^32 - 1 is the robot's
        return i

    @property
    def present(self) -> np.ndarray:
        return self.crowd.present[0]

    def tracks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """ids (n,), positions (n, 2), velocities (n, 2) of the present agents."""
        m = self.present
        return self.ids[m].copy(), self.crowd.pos[0, m].copy(), self.crowd.vel[0, m].copy()

    def step(self) -> None:
        """Advance one tick, then replace the walkers that arrived or are held up."""
        p = replace(self.p, steps_per_frame=self.steps_per_tick)
        _, nbrs = rollout(self.crowd, 1, p)
        self.recent_neighbours.append(nbrs[0, :, 0])
        self.time += self.tick
        self._replace_walkers()

    def _replace_walkers(self) -> None:
        """New walkers for those that arrived, strayed or are held up, and for slots left vacant."""
        c = self.crowd
        moved = np.linalg.norm(c.pos[0] - self.anchor, axis=-1) >= HELD_UP_DISTANCE
        self.anchor[moved], self.anchor_time[moved] = c.pos[0, moved], self.time
        held_up = self.time - self.anchor_time > HELD_UP_SECONDS
        arrived = np.linalg.norm(c.pos[0] - c.goal[0], axis=-1) < ARRIVED
        far = np.linalg.norm(c.pos[0], axis=-1) > WORLD_LIMIT
        done = self.present & (c.leader[0] < 0) & (arrived | far | held_up)
        self.held_up += int((done & ~arrived & ~far).sum())
        for slot in sorted(self.vacant):                 # walkers that found no free start before
            if self._spawn(slot):
                self.vacant.discard(slot)
        for s in np.flatnonzero(done):
            taken = int(s)
            c.remove(np.array([taken]))
            if not self._spawn(taken):
                self.vacant.add(taken)

    def _spawn(self, slot: int) -> bool:
        """A new walker in ``slot``; False when no start was free of the others (the slot stays empty)."""
        c = self.crowd
        others = c.pos[0, self.present]
        for _ in range(20):
            lay = scenarios.SAMPLERS[self.scenario](self.rng)
            walkers = np.flatnonzero(lay.leader < 0)
            k = int(self.rng.choice(walkers))
            start = lay.pos[k]
            if len(others) == 0 or np.linalg.norm(others - start, axis=-1).min() >= SPAWN_CLEARANCE:
                break
        else:
            return False
        heading = lay.goal[k] - start
        c.pos[0, slot], c.goal[0, slot] = start, lay.goal[k]
        c.vel[0, slot] = heading / max(np.linalg.norm(heading), 1e-9)
        c.present[0, slot], c.leader[0, slot] = True, -1
        self.anchor[slot], self.anchor_time[slot] = start, self.time
        c.last_seen[0, slot, :] = NEVER
        c.last_seen[0, :, slot] = NEVER
        for past in self.recent_neighbours:
            past[slot, :] = False
            past[:, slot] = False
        self.ids[slot] = self._new_id()
        self.replaced += 1
        return True

    def snapshot(self) -> Snapshot:
        """A copy of the present state, for labelling while the crowd goes on."""
        direct = np.zeros(self.present.shape * 2, bool)
        for past in self.recent_neighbours:
            direct |= past
        return Snapshot(self.crowd.copy(), self.ids.copy(), direct, self.p)

    def ground_truth(self) -> GroundTruth:
        return self.snapshot().ground_truth()


@dataclass
class Snapshot:
    crowd: Crowd
    ids: np.ndarray
    seen_recently: np.ndarray   # (N, N) j in i's neighbour set during the observed window
    p: SimParams

    def ground_truth(self) -> GroundTruth:
        """True effects of removing each present agent now, on every other, over the next PRED_FRAMES."""
        slots = np.flatnonzero(self.crowd.present[0])
        _, nbrs, _, effects = present_removal(self.crowd.copy(), PRED_FRAMES, self.p)
        among = np.ix_(slots, slots)
        effects = effects[0][among]
        direct = (nbrs[0].any(axis=1) | self.seen_recently)[among]
        return GroundTruth(self.ids[slots].copy(), self.crowd.pos[0, slots].copy(), effects,
                           categorise(effects, direct))
