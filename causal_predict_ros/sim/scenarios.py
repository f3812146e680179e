"""Initial layouts of the three scenarios (docs/reference.md, "Scene layouts").

Each sampler returns one scene as slot arrays with the ego in slot 0: positions, goals, leader
(-1 for none). Slots beyond the scene's agents are left empty by :func:`sample_batch`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SCENARIOS = ("open_area", "density", "narrow_street")
MIN_SEPARATION = 0.5   # m between any two starts
CIRCLE_RADIUS = 5.0    # m, the ego's crossing circle (open area)
SQUARE_HALF = 4.0      # m, half side of the square crossed by the other walkers
FOLLOWER_PROB = 0.2
FOLLOW_GAP = 1.2       # m behind the leader's start
FOLLOW_NOISE = 0.9     # m, uniform noise per axis
STREET_LENGTH = 18.0   # m (narrow street, along x)
STREET_WIDTH = 4.0     # m


@dataclass
class Layout:
    pos: np.ndarray     # (n, 2)
    goal: np.ndarray    # (n, 2)
    leader: np.ndarray  # (n,) int64


class _Builder:
    """Adds agents one by one, resampling any start that comes closer than MIN_SEPARATION."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.pos: list[np.ndarray] = []
        self.goal: list[np.ndarray] = []
        self.leader: list[int] = []

    def free(self, p: np.ndarray) -> bool:
        return all(np.hypot(*(p - q)) >= MIN_SEPARATION for q in self.pos)

    def add(self, sample, leader: int = -1, tries: int = 50) -> bool:
        for _ in range(tries):
            start, goal = sample()
            if self.free(start):
                self.pos.append(start)
                self.goal.append(goal)
                self.leader.append(leader)
                return True
        return False

    def add_follower(self) -> bool:
        walkers = [k for k, lead in enumerate(self.leader) if lead < 0]
        lead = int(self.rng.choice(walkers))
        heading = self.goal[lead] - self.pos[lead]
        heading = heading / max(np.hypot(*heading), 1e-9)

        def sample():
            start = self.pos[lead] - FOLLOW_GAP * heading + self.rng.uniform(-FOLLOW_NOISE, FOLLOW_NOISE, 2)
            return start, self.pos[lead].copy()
        return self.add(sample, leader=lead)

    def layout(self) -> Layout:
        return Layout(np.array(self.pos), np.array(self.goal), np.array(self.leader, dtype=np.int64))


def _on_circle(angle: float) -> np.ndarray:
    return CIRCLE_RADIUS * np.array([np.cos(angle), np.sin(angle)])


def _circle_crossers(b: _Builder) -> None:
    """The ego, one roughly head-on walker and one more, each to the antipodal point of its start."""
    rng = b.rng
    ego_angle = rng.uniform(0, 2 * np.pi)
    angles = [ego_angle, ego_angle + np.pi + rng.uniform(-np.pi / 4, np.pi / 4), None]
    for a in angles:
        def sample(a=a):
            a = rng.uniform(0, 2 * np.pi) if a is None else a
            return _on_circle(a), _on_circle(a + np.pi)
        b.add(sample)


def _square_crosser(rng: np.random.Generator):
    """Start on a random side of the square, goal on the opposite side."""
    side = rng.integers(4)
    u, v = rng.uniform(-SQUARE_HALF, SQUARE_HALF, 2)
    start = np.array([-SQUARE_HALF, u])
    goal = np.array([SQUARE_HALF, v])
    rot = np.array([[0, -1], [1, 0]]) if side % 2 else np.eye(2)
    sign = -1 if side >= 2 else 1
    return sign * rot @ start, sign * rot @ goal


def _walkers_and_followers(b: _Builder, n_total: int) -> None:
    while len(b.pos) < n_total:
        if b.rng.random() < FOLLOWER_PROB:
            ok = b.add_follower()
        else:
            ok = b.add(lambda: _square_crosser(b.rng))
        if not ok:
            break


def open_area(rng: np.random.Generator) -> Layout:
    b = _Builder(rng)
    n = int(rng.integers(8, 19))
    _circle_crossers(b)
    _walkers_and_followers(b, n)
    return b.layout()


def density(rng: np.random.Generator) -> Layout:
    """Open area plus agents near the ego's path and walkers behind the ego, in its direction."""
    b = _Builder(rng)
    n = int(rng.integers(8, 19))
    _circle_crossers(b)
    _walkers_and_followers(b, n)
    ego, ego_goal = b.pos[0], b.goal[0]
    heading = (ego_goal - ego) / np.hypot(*(ego_goal - ego))
    side = np.array([-heading[1], heading[0]])
    for _ in range(int(rng.integers(3, 6))):            # near the ego, crossing its path
        def near():
            start = ego + heading * rng.uniform(1.0, 6.0) + side * rng.uniform(-2.5, 2.5)
            return start, start + 2 * (ego + heading * CIRCLE_RADIUS - start)
        b.add(near)
    for _ in range(int(rng.integers(11, 17))):          # behind the ego, walking its way
        def behind():
            start = ego - heading * rng.uniform(0.8, 4.0) + side * rng.uniform(-2.0, 2.0)
            return start, start + heading * 2 * CIRCLE_RADIUS
        b.add(behind)
    return b.layout()


def narrow_street(rng: np.random.Generator) -> Layout:
    """A corridor along x; pedestrians walk from one end to the other, both ways. The ego walks +x."""
    b = _Builder(rng)
    n = int(rng.integers(16, 28))
    half_l, half_w = STREET_LENGTH / 2, STREET_WIDTH / 2
    b.add(lambda: (np.array([-half_l + 2.0, rng.uniform(-half_w, half_w)]),
                   np.array([half_l, rng.uniform(-half_w, half_w)])))
    while len(b.pos) < n:
        def walker():
            direction = 1.0 if rng.random() < 0.5 else -1.0
            start = np.array([direction * -rng.uniform(half_l - 6.0, half_l), rng.uniform(-half_w, half_w)])
            return start, np.array([direction * half_l, rng.uniform(-half_w, half_w)])
        if not b.add(walker):
            break
    return b.layout()


SAMPLERS = {"open_area": open_area, "density": density, "narrow_street": narrow_street}
MAX_AGENTS = {"open_area": 18, "density": 40, "narrow_street": 27}


def sample_batch(scenario: str, n_scenes: int, rng: np.random.Generator):
    """n_scenes layouts as padded arrays: positions, velocities, goals, present, leader."""
    if scenario not in SAMPLERS:
        raise ValueError(f"unknown scenario {scenario!r}; choose one of {', '.join(SCENARIOS)}")
    layouts = [SAMPLERS[scenario](rng) for _ in range(n_scenes)]
    N = MAX_AGENTS[scenario]
    pos = np.zeros((n_scenes, N, 2))
    goal = np.zeros((n_scenes, N, 2))
    present = np.zeros((n_scenes, N), bool)
    leader = np.full((n_scenes, N), -1, np.int64)
    for s, lay in enumerate(layouts):
        n = len(lay.pos)
        pos[s, :n], goal[s, :n], present[s, :n], leader[s, :n] = lay.pos, lay.goal, True, lay.leader
    to_goal = goal - pos
    dist = np.linalg.norm(to_goal, axis=-1, keepdims=True)
    vel = np.where(dist > 0, to_goal / np.where(dist > 0, dist, 1.0), 0.0) * present[..., None]
    return pos, vel, goal, present, leader
