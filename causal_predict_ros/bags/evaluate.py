"""``bag eval``: a bag replayed through the predictor node's prediction path, as fast as the CPU allows.

Every tracks frame goes through :class:`OnlinePredictor` (the node's checks, limits, histories,
resampling, association and Predictor) and is forecast, as the node forecasts every frame it takes;
the forecasts are scored against the bag's own later frames with constant velocity on the same agents
(evaluation/online.py, the demo's scorer). When the bag holds ``/crowd/causal_effects_gt``, the effects
are estimated at the frames that have ground truth and scored against it. The bag is read and decoded
in a second process, as for ``bag convert`` (bags/decode.py).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from .. import stamps
from ..errors import BagError, CausalPredictError
from ..evaluation.latency import latency_percentiles
from ..evaluation.online import OnlineScorer
from ..files import write_json
from ..io import crowd
from ..io.crowd import to_sec
from . import bagio, decode, formats


def evaluate(bag: Path, model: str, topic: str | None = None, effects: bool = True, progress: bool = True,
             plots: Path | None = None, estimator: str = "model") -> dict:
    from tqdm import tqdm

    from ..model import allocator
    from ..model.predictor import Predictor
    from ..tracking.online import OnlinePredictor
    allocator.no_primitive_cache()                      # removal passes of changing shapes: see allocator.py
    predictor = Predictor.load(model, threads=1, estimator=estimator)   # the node's default: one thread
    with bagio.open_bag(bag) as reader:
        track = formats.track_connection(reader.connections, topic)
        if track is None or track.msgtype not in formats.READERS:
            raise BagError(f"{bag}: no track topic" + (f" {topic}" if topic else ""))
        gt = [c for c in reader.connections
              if c.topic == bagio.GROUND_TRUTH_TOPIC and c.msgtype == bagio.POINTCLOUD2] if effects else []
        bagio.check_types(reader, [track, *gt])
        # Ground truth is recorded after the frame it labels: know its stamps before replaying.
        truth_stamps = {stamps.ms(to_sec(m.header.stamp)) for _, _, m in bagio.messages(reader, gt)}
    online = OnlinePredictor(predictor, effects=bool(gt))
    scorer = OnlineScorer()
    times: dict[str, list] = {"forecasts": [], "effects": []}
    counts = {"frames": 0, "frames_refused": 0, "malformed_messages": 0}
    last_scene, span = None, [np.inf, -np.inf]
    t_start = time.perf_counter()
    with decode.DecodedBag(bag, track, gt) as events:
        bar = tqdm(total=track.msgcount + sum(c.msgcount for c in gt), desc="bag eval", unit="msg",
                   disable=not progress, file=sys.stderr)
        for event in events:
            bar.update()
            if isinstance(event, decode.Truth):
                scorer.add_truth(event.stamp, crowd.effects_by_pair(event.columns))
                continue
            if not isinstance(event, decode.Frame):
                counts["malformed_messages"] += 1
                continue
            stamp = event.stamp
            counts["frames"] += 1
            try:
                window = online.add(stamp, event.ids, event.positions)
            except CausalPredictError:
                counts["frames_refused"] += 1
                continue
            span = [min(span[0], stamp), max(span[1], stamp)]
            scorer.add_tracks(stamp, window.ids, window.history[:, -1])
            t0 = time.perf_counter()
            if stamps.ms(stamp) in truth_stamps:
                result = online.predict(window)
                times["effects"].append(time.perf_counter() - t0)
                scorer.add_effects(stamp, crowd.effects_by_pair(
                    crowd.effect_columns(result.ids, result.positions, result.effects, result.category)))
            else:
                result = online.forecast(window)
                times["forecasts"].append(time.perf_counter() - t0)
            forecasts = {int(i): f for i, f in zip(result.ids, result.forecasts) if np.isfinite(f).all()}
            scorer.add_forecasts(stamp, forecasts)
            last_scene = (result.ids, result.positions, forecasts)
        bar.close()
    wall = time.perf_counter() - t_start
    if not counts["frames"] - counts["frames_refused"]:
        raise BagError(f"topic {track.topic}: no usable tracks frame")
    summary = scorer.summary()
    bag_seconds = float(span[1] - span[0])
    out = {**summary, **counts, "bag": str(bag), "model": str(model), "topic": track.topic, "format": track.msgtype,
           "bag_seconds": bag_seconds, "wall_seconds": wall, "faster_than_real_time": bag_seconds / wall,
           **latency_percentiles("forecast", times["forecasts"]), **latency_percentiles("effects", times["effects"])}
    if plots is not None:
        from ..evaluation.plots import online_summary
        Path(plots).mkdir(parents=True, exist_ok=True)
        online_summary(summary, last_scene, list(scorer.effect_pairs),
                       {k: np.asarray(v) * 1000 for k, v in times.items()}, Path(plots) / "bag_eval.png",
                       title=f"{Path(bag).name}: {Path(str(model)).stem}")
    return out


def run(args) -> int:
    result = evaluate(args.bag, args.model, args.topic, effects=not args.no_effects, progress=not args.quiet,
                      plots=args.plots, estimator=args.estimator)
    write_json(args.json, result)
    cv = "" if result["cv_ade"] is None else f" (constant velocity {result['cv_ade']:.3f} / {result['cv_fde']:.3f})"
    ade = "-" if result["ade"] is None else f"{result['ade']:.3f} / {result['fde']:.3f}"
    ace = "" if result["ace"] is None else f", ACE {result['ace']:.4f}"
    print(f"{result['scored']} forecasts scored: ADE / FDE {ade}{cv}{ace}; "
          f"{result['faster_than_real_time']:.1f}x real time", file=sys.stderr)
    return 0
