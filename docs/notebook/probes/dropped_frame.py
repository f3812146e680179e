"""Probe: how far a frame the predictor never received reaches into its later forecasts.

    .venv/bin/python docs/notebook/probes/dropped_frame.py [--frames 240] [--drop 50 120 200]

Replays the first frames of the shipped zara1 sample bag through the node's prediction path
(OnlinePredictor, `ethucy_zara1_ranking`) once whole and once without each frame in --drop, and prints,
for each, the times after the dropped frame at which a forecast differs by 1 mm or more (test_ethucy_live
compares live and replayed forecasts only where the node received the track history's whole span).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from causal_predict_ros.bags import bagio, formats
from causal_predict_ros.errors import CausalPredictError
from causal_predict_ros.io import crowd
from causal_predict_ros.model.predictor import Predictor
from causal_predict_ros.tracking.history import TrackHistory
from causal_predict_ros.tracking.online import OnlinePredictor

BAG = Path(__file__).resolve().parents[3] / "bags" / "zara1_test"


def forecasts(predictor, frames, drop: set[int]) -> dict[float, dict[int, np.ndarray]]:
    online, out = OnlinePredictor(predictor, effects=False), {}
    for k, (stamp, ids, positions) in enumerate(frames):
        if k in drop:
            continue
        try:
            window = online.add(stamp, ids, positions)
        except CausalPredictError:
            continue
        result = online.forecast(window)
        out[stamp] = {int(i): f for i, f in zip(result.ids, result.forecasts)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=240)
    ap.add_argument("--drop", type=int, nargs="+", default=[50, 120, 200])
    args = ap.parse_args()
    frames = []
    with bagio.open_bag(BAG) as reader:
        for c, _, msg in bagio.messages(reader, reader.connections):
            header, ids, positions = formats.read_frame(c.msgtype, msg)
            frames.append((crowd.to_sec(header.stamp), ids, positions))
            if len(frames) == args.frames:
                break
    predictor = Predictor.load("ethucy_zara1_ranking", threads=1)
    whole = forecasts(predictor, frames, set())
    print(f"track history span {TrackHistory().keep:.1f} s; {len(frames)} frames")
    for d in args.drop:
        without = forecasts(predictor, frames, {d})
        after = sorted({round(t - frames[d][0], 2) for t, got in without.items() for i, f in got.items()
                        if i in whole[t] and np.nanmax(np.abs(f - whole[t][i])) >= 1e-3})
        print(f"frame {d} dropped: forecasts differ at {after} s after it")


if __name__ == "__main__":
    main()
