"""The demo's listener: records the crowd topics to a bag and scores the run as it goes."""
from __future__ import annotations

import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.serialization import serialize_message
from sensor_msgs.msg import PointCloud2

from .. import stamps
from ..evaluation.latency import latency_percentiles
from ..evaluation.online import OnlineScorer
from ..io import crowd as tables
from ..io.table import TableError
from .common import to_sec

RECORDED = {"/crowd/tracks": "sensor_msgs/msg/PointCloud2", "/crowd/forecasts": "sensor_msgs/msg/PointCloud2",
            "/crowd/causal_effects": "sensor_msgs/msg/PointCloud2",
            "/crowd/causal_effects_gt": "sensor_msgs/msg/PointCloud2"}
# The predictor node's diagnostics the summary keeps (their last values): how its effects kept up.
PREDICTOR_KEYS = ("frames_predicted", "frames_skipped", "frames_with_effects", "effect_frames_skipped",
                  "effect_frames_without_prior", "effect_frames_prior_too_old", "prior_passes",
                  "prior_age_p50_ms", "prior_age_p95_ms")


class DemoMonitor(Node):
    def __init__(self, writer=None):
        super().__init__("demo_monitor")
        self.writer = writer
        self.lock = threading.Lock()
        self.scorer = OnlineScorer()
        self.connections = {}
        if writer is not None:
            from rosbags.typesys import Stores, get_typestore
            store = get_typestore(Stores.ROS2_JAZZY)
            self.connections = {t: writer.add_connection(t, kind, typestore=store) for t, kind in RECORDED.items()}
        self.track_arrival: dict[int, float] = {}
        self.latency: list[float] = []            # tracks received -> forecasts received, s
        self.effects_latency: list[float] = []    # tracks received -> effects received, s
        self.counts = dict.fromkeys(RECORDED, 0)
        self.agents = 0
        self.last_tracks = None
        self.last_scene = None      # (ids, positions, forecasts by id) of the newest forecast, for the plot
        self.predictor: dict[str, str] = {}
        for topic in RECORDED:
            self.create_subscription(PointCloud2, topic, lambda m, t=topic: self.on_message(t, m), 50)
        self.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, 10)

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == "predictor_node":
                values = {kv.key: kv.value for kv in status.values if kv.key in PREDICTOR_KEYS}
                with self.lock:
                    self.predictor = values

    def on_message(self, topic: str, msg: PointCloud2) -> None:
        now = time.perf_counter()
        stamp = to_sec(msg.header.stamp)
        key = stamps.ms(stamp)
        with self.lock:
            self.counts[topic] += 1
            if self.writer is not None:
                self.writer.write(self.connections[topic], time.time_ns(), serialize_message(msg))
            try:
                if topic == "/crowd/tracks":
                    ids, pos, _ = tables.read_tracks(msg)
                    self.track_arrival[key] = now
                    self.agents = len(ids)
                    self.scorer.add_tracks(stamp, ids, pos)
                    self.last_tracks = (ids, pos)
                elif topic == "/crowd/forecasts":
                    forecasts = tables.read_forecasts(msg)
                    if key in self.track_arrival:
                        self.latency.append(now - self.track_arrival[key])
                    for old in [k for k in self.track_arrival if k < key - 10_000]:
                        del self.track_arrival[old]
                    self.scorer.add_forecasts(stamp, forecasts)
                    if self.last_tracks is not None:
                        self.last_scene = (*self.last_tracks, forecasts)
                elif topic == "/crowd/causal_effects":
                    if key in self.track_arrival:
                        self.effects_latency.append(now - self.track_arrival[key])
                    self.scorer.add_effects(stamp, tables.read_effects(msg))
                else:
                    self.scorer.add_truth(stamp, tables.read_effects(msg))
            except TableError as e:
                self.get_logger().warning(f"{topic}: {e}", throttle_duration_sec=5.0)

    def status(self) -> dict:
        """The scores so far, message counts, and latencies (p50, p95, samples) of forecasts and effects."""
        with self.lock:
            s = self.scorer.summary()
            s.update(agents=self.agents, messages=dict(self.counts), latency_samples=len(self.latency),
                     effects_samples=len(self.effects_latency), **latency_percentiles("latency", self.latency),
                     **latency_percentiles("effects_latency", self.effects_latency),
                     predictor_diagnostics=dict(self.predictor))
            return s
