"""How fast the simulator node's live crowd walks, 30 s at a time: the share of walkers slower than
SLOW, their mean speed, and how many walkers were replaced (and of those, held up). A walker's speed
is its displacement over the last 0.4 s (a frame, as for a scene set's present frame in live_gap.py),
sampled every 1 s of simulated time from the crowd's start (no warm-up). ``--no-held-up``: the crowd
as it was before walkers held up were replaced (sim/live.py's HELD_UP_SECONDS made infinite).

    .venv/bin/python docs/notebook/probes/live_jam.py [--scenario density] [--seconds 360] [--seed 0] [--no-held-up]
"""
from __future__ import annotations

import argparse
import json
from collections import deque

import numpy as np

from causal_predict_ros.constants import FRAME_DT
from causal_predict_ros.sim import live as live_module
from causal_predict_ros.sim.live import LiveCrowd

SLOW = 0.3      # m/s: a walker slower than this over a frame is counted slow


def without_held_up_rule() -> None:
    live_module.HELD_UP_SECONDS = np.inf


def frame_speeds(now: tuple[np.ndarray, np.ndarray], then: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Speeds (m/s) of the agents in both (ids, positions) snapshots, FRAME_DT apart."""
    at = {int(i): p for i, p in zip(*then)}
    kept = [(p, at[int(i)]) for i, p in zip(*now) if int(i) in at]
    return np.array([np.linalg.norm(a - b) / FRAME_DT for a, b in kept])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="density")
    ap.add_argument("--seconds", type=float, default=360.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-held-up", action="store_true", help="the crowd without the held-up rule")
    args = ap.parse_args()
    if args.no_held_up:
        without_held_up_rule()
    live = LiveCrowd(args.scenario, args.seed, tick=0.1)
    ticks_per_frame = int(round(FRAME_DT / live.tick))
    recent: deque = deque(maxlen=ticks_per_frame + 1)
    ticks_per_block = 300
    for _ in range(int(args.seconds / (ticks_per_block * live.tick))):
        speed = []
        for k in range(ticks_per_block):
            live.step()
            walker = live.present & (live.crowd.leader[0] < 0)
            recent.append((live.ids[walker].copy(), live.crowd.pos[0, walker].copy()))
            if k % 10 == 0 and len(recent) == recent.maxlen:
                speed.append(frame_speeds(recent[-1], recent[0]))
        s = np.concatenate(speed)
        print(json.dumps({"from_s": round(live.time - ticks_per_block * live.tick), "to_s": round(live.time),
                          "agents": int(live.present.sum()), "below_0.3_m_s": round(float((s < SLOW).mean()), 3),
                          "mean_m_s": round(float(s.mean()), 3), "replaced": live.replaced,
                          "held_up": live.held_up}), flush=True)


if __name__ == "__main__":
    main()
