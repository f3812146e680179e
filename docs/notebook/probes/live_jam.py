"""How fast the simulator node's live crowd walks, 30 s at a time: the share of walkers slower than
0.3 m/s, their mean speed, and how many walkers were replaced (and of those, held up). Sampled every
1 s of simulated time from the crowd's start (no warm-up).

    .venv/bin/python docs/notebook/probes/live_jam.py [--scenario density] [--seconds 360] [--seed 0]
"""
from __future__ import annotations

import argparse
import json

import numpy as np

from causal_predict_ros.sim.live import LiveCrowd

SLOW = 0.3      # m/s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="density")
    ap.add_argument("--seconds", type=float, default=360.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    live = LiveCrowd(args.scenario, args.seed, tick=0.1)
    ticks_per_block = 300
    for _ in range(int(args.seconds / (ticks_per_block * live.tick))):
        speed = []
        for k in range(ticks_per_block):
            live.step()
            if k % 10 == 0:
                walker = live.present & (live.crowd.leader[0] < 0)
                speed.append(np.linalg.norm(live.crowd.vel[0, walker], axis=-1))
        s = np.concatenate(speed)
        print(json.dumps({"from_s": round(live.time - ticks_per_block * live.tick), "to_s": round(live.time),
                          "agents": int(live.present.sum()), "below_0.3_m_s": round(float((s < SLOW).mean()), 3),
                          "mean_m_s": round(float(s.mean()), 3), "replaced": live.replaced,
                          "held_up": getattr(live, "held_up", None)}), flush=True)   # None: before the rule


if __name__ == "__main__":
    main()
