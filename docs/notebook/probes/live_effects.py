"""Estimated against true effects on the simulator's live crowd, by how long the agent has been tracked.

Runs the live open-area crowd (sim/live.py, the simulator node's crowd) for ``--frames`` ticks of
0.1 s, predicts every 4th tick through the online path's history (tracking/), and pairs each raw
estimated effect (Predictor.predict, before the online path's rules) with the simulator's `present`
ground truth. Groups by the number of grid steps (0.4 s) the affected agent was observed, which is
what tracking/online.py's MIN_STEPS_FOR_EFFECTS rests on.

``--ade``: instead, forecast ADE of the model against constant velocity (the demo's reference) on
agents with a full 3.2 s history, over the crowd's first 30 s and the 250 s after, without warm-up:
what LiveCrowd's ``warmup`` rests on.

    .venv/bin/python docs/notebook/probes/live_effects.py [--frames 1200] [--out docs/results/live_effects.json]
    .venv/bin/python docs/notebook/probes/live_effects.py --ade [--out docs/results/live_ade.json]
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from causal_predict_ros import Predictor
from causal_predict_ros.constants import FRAME_DT, NON_CAUSAL_MAX, PRED_FRAMES
from causal_predict_ros.sim.live import LiveCrowd
from causal_predict_ros.tracking.online import MIN_STEPS_FOR_EFFECTS, OnlinePredictor


def pairs(model: str, frames: int, seed: int) -> np.ndarray:
    """Rows (estimated, true, observed steps of the affected agent)."""
    predictor = Predictor.load(model, threads=2)
    live, online = LiveCrowd("open_area", seed, tick=0.1), OnlinePredictor(predictor)
    rows = []
    for k in range(frames):
        live.step()
        ids, pos, _ = live.tracks()
        window = online.add(live.time, ids, pos)
        if k < 100 or k % 4:
            continue
        est = predictor.predict(window.history).effects
        truth = live.ground_truth()
        slot = {int(i): n for n, i in enumerate(truth.ids)}
        # Tracks of walkers that just arrived stay in the history a while (forget_after): scored are the
        # agents present now.
        here = np.array([int(i) in slot for i in window.ids], dtype=bool)
        at = np.array([slot[int(i)] for i in window.ids[here]], dtype=np.int64)
        est, true = est[np.ix_(here, here)], truth.effects[np.ix_(at, at)]
        steps = np.isfinite(window.history[here]).all(-1).sum(-1)
        off = ~np.eye(len(at), dtype=bool)
        rows.append(np.stack([est[off], true[off], np.broadcast_to(steps[:, None], est.shape)[off]], -1))
    return np.concatenate(rows)


def ade_by_period(model: str, seed: int, periods=((0.0, 30.0), (30.0, 280.0))) -> list[dict]:
    """Model and constant-velocity ADE per period of the crowd's time, full histories only."""
    predictor = Predictor.load(model, threads=2)
    live, online = LiveCrowd("open_area", seed, tick=FRAME_DT), OnlinePredictor(predictor)
    frames = []
    while live.time < periods[-1][1] + PRED_FRAMES * FRAME_DT:
        live.step()
        ids, pos, _ = live.tracks()
        frames.append((live.time, dict(zip(ids.tolist(), pos)), online.add(live.time, ids, pos)))
    out = []
    for lo, hi in periods:
        model_ade, cv_ade = [], []
        for k, (t, _, window) in enumerate(frames[:-PRED_FRAMES]):
            if not lo <= t < hi:
                continue
            full = np.isfinite(window.history).all((-1, -2))
            forecasts = predictor.predict(window.history, effects=False).forecasts
            for a in np.flatnonzero(full):
                future = [frames[k + s][1].get(int(window.ids[a])) for s in range(1, PRED_FRAMES + 1)]
                if any(f is None for f in future):
                    continue
                h = window.history[a]
                cv = h[-1] + (h[-1] - h[-2]) * np.arange(1, PRED_FRAMES + 1)[:, None]
                model_ade.append(np.linalg.norm(forecasts[a] - future, axis=-1).mean())
                cv_ade.append(np.linalg.norm(cv - future, axis=-1).mean())
        out.append({"from_s": lo, "to_s": hi, "forecasts": len(model_ade), "model_ade": float(np.mean(model_ade)),
                    "cv_ade": float(np.mean(cv_ade))})
        print(json.dumps(out[-1]), flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="synthetic_ranking_present")
    ap.add_argument("--frames", type=int, default=1200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ade", action="store_true", help="model against constant velocity by period instead")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    if args.ade:
        out = args.out or Path("docs/results/live_ade.json")
        result = {"model": args.model, "seed": args.seed, "periods": ade_by_period(args.model, args.seed)}
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=2) + "\n")
        return
    args.out = args.out or Path("docs/results/live_effects.json")
    est, true, steps = pairs(args.model, args.frames, args.seed).T
    error = np.abs(est - true)
    by_steps = []
    for s in range(1, 9):
        m = steps == s
        nc = m & (true <= NON_CAUSAL_MAX)
        by_steps.append({"observed_steps": s, "pairs": int(m.sum()), "ace": float(error[m].mean()),
                         "non_causal_pairs": int(nc.sum()), "non_causal_mean_estimate": float(est[nc].mean()),
                         "non_causal_p99_estimate": float(np.percentile(est[nc], 99))})
        print(json.dumps(by_steps[-1]), flush=True)
    kept = steps >= MIN_STEPS_FOR_EFFECTS
    spurious = (est > 0.5) & (true <= NON_CAUSAL_MAX)
    result = {"model": args.model, "frames": args.frames, "seed": args.seed, "pairs": int(len(est)),
              "ace_all": float(error.mean()), "ace_kept": float(error[kept].mean()),
              "min_steps_for_effects": MIN_STEPS_FOR_EFFECTS,
              "spurious_pairs": int(spurious.sum()),
              "spurious_with_one_step_agent": int((spurious & (steps == 1)).sum()),
              "by_observed_steps": by_steps}
    print(json.dumps({k: v for k, v in result.items() if k != "by_observed_steps"}))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
