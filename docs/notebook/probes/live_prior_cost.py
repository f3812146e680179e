"""What one rollout-prior pass costs on the simulator node's live density crowd, for two models, and
what the simulator's ground truth costs, every 15 s of the crowd's time (after the node's 30 s warm-up),
at one thread, each pass timed three times after one untimed.

    .venv/bin/python docs/notebook/probes/live_prior_cost.py runs/hd/QR.pt models/synthetic_effect_head.pt \
        [--ticks 900] [--no-held-up]
"""
from __future__ import annotations

import argparse
import time

from live_jam import without_held_up_rule  # a probe beside this one

from causal_predict_ros import Predictor
from causal_predict_ros.sim.live import LiveCrowd
from causal_predict_ros.tracking.online import OnlinePredictor


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs=2)
    ap.add_argument("--ticks", type=int, default=900)
    ap.add_argument("--no-held-up", action="store_true", help="the crowd without the held-up rule")
    args = ap.parse_args()
    if args.no_held_up:
        without_held_up_rule()
    predictors = [Predictor.load(m, threads=1) for m in args.models]
    live = LiveCrowd("density", 0, tick=0.1, warmup=30.0)
    online = OnlinePredictor(predictors[0])
    for k in range(args.ticks):
        live.step()
        ids, pos, _ = live.tracks()
        history = online.add(live.time, ids, pos).history
        if k % 150 != 149:
            continue
        ms = []
        for p in predictors:
            p.rollout_prior(history)
            start = time.perf_counter()
            for _ in range(3):
                p.rollout_prior(history)
            ms.append((time.perf_counter() - start) / 3 * 1000)
        start = time.perf_counter()
        live.ground_truth()
        truth = (time.perf_counter() - start) * 1000
        print(f"t {live.time:5.0f} s agents {len(history)} prior " + " ".join(f"{m:.0f} ms" for m in ms)
              + f" truth {truth:.0f} ms", flush=True)


if __name__ == "__main__":
    main()
