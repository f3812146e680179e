"""Real pedestrians live: the first SECONDS of the shipped zara1 sample bag (the ETH-UCY zara1 test scene)
played with `bag play --clock` at 4x into a sim-time predictor node running `ethucy_zara1_ranking` (trained without
zara1) with effects on. Its live forecasts are those the offline path makes (one prediction path),
far better than the simulator-trained default's on real people, and at constant velocity's level: the
issue's goal of 0.85x constant velocity's ADE is not met (docs/ethucy.md)."""
import json
import subprocess
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import PointCloud2

from causal_predict_ros.bags import bagio, formats
from causal_predict_ros.errors import CausalPredictError
from causal_predict_ros.evaluation.online import OnlineScorer
from causal_predict_ros.io import crowd
from causal_predict_ros.model.predictor import Predictor
from causal_predict_ros.nodes.common import to_sec
from causal_predict_ros.tracking.history import TrackHistory
from causal_predict_ros.tracking.online import OnlinePredictor
from helpers import run_cli
from ros_probe import ENV, WAIT, NodeProcess, diagnostic
from test_bag_ros import bag_command

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags" / "zara1_test"
TOPICS = ("/crowd/tracks", "/crowd/forecasts", "/crowd/causal_effects")
SECONDS = 90.0           # of the bag's 360 s (the suite's time budget)
HISTORY_SPAN = TrackHistory().keep      # s of samples a track history keeps


def _first_seconds(bag: Path, out: Path, seconds: float) -> tuple[Path, int]:
    """A copy of ``bag`` (a tracks topic alone) with only its messages of the first ``seconds``, and their
    number."""
    kept = 0
    with bagio.open_bag(bag) as reader, bagio.write_bag(out) as writer:
        start = reader.start_time
        assert [c.topic for c in reader.connections] == ["/crowd/tracks"]
        connections = {c.id: bagio.add_connection(writer, c.topic, c.msgtype) for c in reader.connections}
        for c, t, raw in bagio.raw_messages(reader, reader.connections):
            if t - start < seconds * 1e9:
                writer.write(connections[c.id], t, raw)
                kept += 1
    return out, kept


def _replayed(bag: Path, wanted, model) -> tuple[dict[float, dict[int, np.ndarray]], list[float]]:
    """Forecasts of ``model`` by the node's prediction path (OnlinePredictor, as ``bag eval`` runs it) at the
    stamps in ``wanted``, every frame of ``bag`` added to its histories as the node adds each it takes (and
    refuses the ones it refuses: ETH-UCY's scenes have gaps), and the stamps of all the bag's frames."""
    online = OnlinePredictor(Predictor.load(model, threads=1), effects=False)
    out, stamps = {}, []
    with bagio.open_bag(bag) as reader:
        for c, _, msg in bagio.messages(reader, reader.connections):
            header, ids, positions = formats.read_frame(c.msgtype, msg)
            stamp = crowd.to_sec(header.stamp)
            stamps.append(stamp)
            try:
                window = online.add(stamp, ids, positions)
            except CausalPredictError:
                continue
            if stamp in wanted:
                result = online.forecast(window)
                out[stamp] = {int(i): f for i, f in zip(result.ids, result.forecasts)}
    return out, stamps


def test_zara1_stream_through_the_node_with_the_real_pedestrian_model(probe, tmp_path):
    bag, frames = _first_seconds(BAG, tmp_path / "zara1_start", SECONDS)
    probe.listen_fresh([*((t, PointCloud2) for t in TOPICS), ("/diagnostics", DiagnosticArray)])
    pred = NodeProcess("predictor_node", ENV, model="ethucy_zara1_ranking", use_sim_time=True, effects=True)
    try:
        probe.wait_until(lambda: diagnostic(probe, "predictor_node") is not None, "the predictor up")
        play = subprocess.run(bag_command("play", bag, "--clock", "--rate", 4), env=ENV, capture_output=True,
                              text=True, timeout=600)
        assert play.returncode == 0, play.stderr
        last = max(to_sec(m.header.stamp) for m in probe.messages("/crowd/tracks"))
        probe.wait_until(lambda: any(to_sec(m.header.stamp) == last for m in probe.messages("/crowd/forecasts")),
                         "the forecasts of the last frame", timeout=WAIT)
        time.sleep(1.5)                                 # one more diagnostics status: the whole stream's counts
        diag = diagnostic(probe, "predictor_node")
    finally:
        assert pred.stop() == 0
    scorer = OnlineScorer()
    tracks = probe.messages("/crowd/tracks")
    forecasts = probe.messages("/crowd/forecasts")
    for msg in forecasts:
        scorer.add_forecasts(to_sec(msg.header.stamp), crowd.read_forecasts(msg))
    for msg in sorted(tracks, key=lambda m: to_sec(m.header.stamp)):
        ids, positions, _ = crowd.read_tracks(msg)
        scorer.add_tracks(to_sec(msg.header.stamp), ids, positions)
    s = scorer.summary()
    assert len(tracks) >= 0.9 * frames             # (the player waits for the node, not for this probe)
    unforecast = sorted({to_sec(m.header.stamp) for m in tracks} - {to_sec(m.header.stamp) for m in forecasts})
    # The node keeps up with the 4x stream (0.1 s a frame): 356-357 of the 357 frames it accepted in the
    # bag's first 150 s, right after the ETH-UCY training tests and beside a busy process alike (2026-12-20).
    # It forecast 77-90% of them while the player ticked /clock every 0.01 s of bag time, 400 times a second
    # at 4x, and the node spent most of a core on those ticks (docs/notebook/2026-12-20-clock-ticks.md).
    assert len(forecasts) >= 0.9 * len(tracks) and s["scored"] >= 2.5 * frames, (
        diag, unforecast[:5], unforecast[-5:], len(unforecast))
    # Effects come from a child at a low priority, as the CPU allows: 356-357 of the 357 frames of 150 s
    # here, 0.8 for a loaded machine.
    assert len(probe.messages("/crowd/causal_effects")) >= 0.8 * len(forecasts), diag
    # The node's path, replayed: the bag's frames, forecast offline at the stamps it forecast. (Which frames
    # it forecasts depends on the machine's load; the whole bag's offline ADE differed from the live one by
    # 0.3% here and 2.7% in CI, on 1,242 against 1,191 scored forecasts.) A frame that the node's best-effort
    # subscription dropped changes the histories it keeps (HISTORY_SPAN s), so the replay must give the same
    # forecasts, to 1 mm and for the same agents, where every frame of that span was forecast by the node,
    # hence received: one frame dropped in CI had made 5.1% of the 90 s stream's forecasts differ
    # (2026-12-22). Replayed without one of its frames, the bag's forecasts differ 0.4-2.8 s after it and
    # nowhere else (docs/notebook/probes/dropped_frame.py, docs/results/dropped_frame_zara1.txt). A frame
    # received but skipped under load also leaves its span out: with 10% of the frames unforecast (the most
    # allowed above), scattered, 0.9^10 = 35% keep the ten frames before them whole, so a quarter is asked.
    live = {to_sec(m.header.stamp): crowd.read_forecasts(m) for m in forecasts}
    replayed, stamps = _replayed(bag, live, "ethucy_zara1_ranking")
    unseen = np.array(sorted(set(stamps) - set(live)))
    received = [t for t in live if not np.any((unseen > t - HISTORY_SPAN) & (unseen < t))]
    assert len(received) >= 0.25 * len(live), (len(received), len(live), unseen)
    other_agents = [(t, sorted(live[t]), sorted(replayed.get(t, ()))) for t in received
                    if set(live[t]) != set(replayed.get(t, ()))]
    assert not other_agents, other_agents[:3]
    close = [np.nanmax(np.abs(f - replayed[t][i])) < 1e-3 for t in received for i, f in live[t].items()]
    assert all(close), (np.mean(close), len(close), unseen)
    # Its own process: `bag eval` forks a reader, and this one has DDS and the probe's threads running.
    r = run_cli("bag", "eval", bag, "--model", "synthetic_effect_head", "--no-effects", "--json",
                tmp_path / "synthetic.json", "--quiet")
    assert r.returncode == 0, r.stderr
    synthetic = json.loads((tmp_path / "synthetic.json").read_text())
    print(f"live: {s['scored']} scored, ADE {s['ade']:.3f} against constant velocity's {s['cv_ade']:.3f} "
          f"({s['ade'] / s['cv_ade']:.2f}x); {np.mean(close):.1%} of {len(close)} forecasts as replayed "
          f"({len(received)} of {len(live)} frames with every frame before received, {len(unseen)} unforecast); "
          f"synthetic default offline {synthetic['ade']:.3f}")
    assert s["ade"] <= 0.85 * synthetic["ade"], (s, synthetic)
    # At constant velocity's level (the goal, 0.85x, is not met): 1.03x over the first 90 s
    # (printed by this test, AMD EPYC, 2026-12-21), 1.05x over the first 150 s, 1.02x over the whole scene.
    assert s["ade"] <= 1.1 * s["cv_ade"], s
