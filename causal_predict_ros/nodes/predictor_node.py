"""predictor_node: forecasts and per-neighbour causal effects for the tracked crowd, at sensor rate.

Every accepted tracks frame updates the id-keyed histories (tracking/history.py) and becomes the
pending window. Worker threads follow, each taking only the newest window waiting for it
(nodes/newest.py: a window replaced before a worker reached it is counted as skipped, so the node
never queues stale work):
- the forecast worker runs one forward pass and publishes forecasts and their markers at once, which
  is what a planner is waiting for;
- the effects worker takes the newest forecast window once its previous effects pass is done (the
  model's effect head, or the removal pass: parameter ``effect_estimator``), has the pass computed by
  a child process at a lower CPU priority (tracking/effects_process.py), and publishes every
  neighbour's effect and the causal-link markers. Effects therefore come at the rate the CPU allows
  (every frame for small crowds), never delaying the forecasts behind them;
- for an effect head that reads a rollout prior (the default model's), whose pass is nine tenths
  prior, a third worker keeps the newest prior computed in a child process of its own at the lowest
  priority (tracking/prior_cache.py), the forecast worker keeps its pass's encoding, and the effects
  process runs only the head on that encoding with the newest prior there is (within MAX_PRIOR_AGE
  of the frame; before the first one, the whole pass; with only an older one, no effects for that
  frame). The head costs half a forecast pass or less, so effects
  come with nearly every frame, where the whole pass could follow only some.
Malformed frames (bad layout, NaN or out-of-bound coordinates, duplicate ids, another frame_id, stamps
going backwards) are rejected and counted; the node keeps serving the valid ones. Work per frame is
bounded (``max_agents``, ``max_effect_agents``: tracking/online.py). Outputs carry the stamp of the
tracks they were computed from.

Topics have relative names, so a namespace or a remap moves them. The tracks subscription is best
effort, which both reliable and best-effort publishers connect to (a stale frame is worth nothing to
a forecaster, so nothing is lost by not asking for retransmission); the outputs are published
reliable, which both kinds of subscriber accept.
"""
from __future__ import annotations

import sys
import threading
import time
import traceback
from collections import deque

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from ..constants import CAUSAL_MIN, DEFAULT_MODEL, EFFECT_ESTIMATOR_HELP, EFFECT_ESTIMATORS
from ..errors import CausalPredictError, ConfigError, FrameError, ParameterError
from ..evaluation.latency import latency_percentiles
from ..io import crowd as tables
from ..io import table
from ..tracking.effects_process import EffectsProcess, PriorProcess
from ..tracking.history import MAX_COORDINATE, StaleFrame, TrackHistory
from ..tracking.online import Limits, OnlinePredictor
from ..tracking.prior_cache import PriorCache
from . import common
from .newest import Newest

INPUTS = ("pointcloud2", "markerarray", "posearray")
ODOM_MAX_AGE = 0.5   # s: older robot odometry is not merged into a frame


class PredictorNode(Node):
    def __init__(self):
        super().__init__("predictor_node")
        model = common.declare(self, "model", DEFAULT_MODEL, "model file, or the name of a shipped model")
        self.input = common.declare(self, "input", "pointcloud2", "message type of the tracks input", choices=INPUTS)
        odom = common.declare(self, "robot_odom_topic", "", "nav_msgs/Odometry of the robot (empty: none)")
        self.frame_id = common.declare(self, "frame_id", "map", "frame of the published messages")
        effects = common.declare(self, "effects", True, "estimate every neighbour's causal effect")
        threads = common.declare(self, "threads", 1, "torch intra-op threads of the forecast worker and of the "
                                 "effects process, which run side by side", low=1, high=64)
        max_gap = common.declare(self, "max_gap", 1.0, "longest gap (s) interpolated inside a track",
                                 low=0.1, high=10.0)
        forget = common.declare(self, "forget_after", 2.0, "a track unseen this long (s) starts afresh",
                                low=0.1, high=60.0)
        limits = Limits(
            max_agents=common.declare(self, "max_agents", Limits.max_agents, "a tracks frame with more agents keeps "
                                      "the nearest ones: to the robot when there is one, else to the frame's median "
                                      "position", low=1, high=100000),
            max_effect_agents=common.declare(self, "max_effect_agents", Limits.max_effect_agents, "the effects pass "
                                             "runs on at most this many agents, nearest the same centre; the others "
                                             "get forecasts without effects", low=2, high=10000),
            max_coordinate=common.declare(self, "max_coordinate", MAX_COORDINATE, "a frame with |x| or |y| above "
                                          "this (m) is rejected", low=1.0, high=1e9))
        estimator = common.declare(self, "effect_estimator", "model", EFFECT_ESTIMATOR_HELP, choices=EFFECT_ESTIMATORS)
        # torch is imported here, not with the module: the node's child processes start by importing the
        # module that started the node (multiprocessing's spawn), and the prior process needs no torch
        # (it was a third of the node's resident memory there).
        from ..model.predictor import Predictor, resolve_model
        try:
            predictor = Predictor.load(model, threads=threads, estimator=estimator)
        except ConfigError as e:                # an estimator the model cannot run (not a bad model file)
            raise ParameterError(f"parameter effect_estimator: {e}") from None
        # Effects are best-effort, in a process of their own (tracking/effects_process.py), for either
        # estimator: the forecasts, callbacks and DDS keep their latency however long a pass takes. (An
        # effect head's pass in the forecast worker, right after the forecasts, doubled their p95 latency
        # in the demo: 22 -> 44 ms, docs/notebook/2026-12-15-effect-head.md.)
        prior = predictor.model.prior_settings()
        stale_prior = effects and predictor.estimator == "head" and prior is not None
        self.effects_process = EffectsProcess(resolve_model(model), threads, estimator=predictor.estimator) \
            if effects else None
        self.prior_process = PriorProcess(prior, threads) if stale_prior else None
        self.priors = PriorCache() if stale_prior else None
        history = TrackHistory(max_gap=max_gap, forget_after=forget, max_coordinate=limits.max_coordinate,
                               max_tracks=limits.max_tracks)
        self.online = OnlinePredictor(predictor, effects, history, effects_predictor=self.effects_process,
                                      limits=limits)
        self.forecast_pub = self.create_publisher(PointCloud2, "crowd/forecasts", 10)
        self.effects_pub = self.create_publisher(PointCloud2, "crowd/causal_effects", 10)
        self.markers_pub = self.create_publisher(MarkerArray, "crowd/markers", 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", 10)
        kind, callback = {"pointcloud2": (PointCloud2, self.on_cloud), "markerarray": (MarkerArray, self.on_markers),
                          "posearray": (PoseArray, self.on_poses)}[self.input]
        self.create_subscription(kind, "crowd/tracks", callback, qos_profile_sensor_data)
        self.odom = None
        if odom:
            self.create_subscription(Odometry, odom, self.on_odom, qos_profile_sensor_data)
        self.forecast_markers = common.MarkerIds("forecasts")
        self.link_markers = common.MarkerIds("causal_links")
        # The newest window waiting for each worker, and what the diagnostics report.
        self.to_forecast, self.to_effects, self.to_prior = Newest(), Newest(), Newest()
        self.received = self.predicted = self.with_effects = self.rejected = self.stale = self.cut = 0
        self.without_prior = 0                  # head frames before the first prior: the whole pass ran
        self.prior_too_old = 0                  # head frames whose newest prior was too old: no effects
        self.closing = threading.Event()     # set first at shutdown: nothing is published after it
        self.arrivals = deque(maxlen=200)       # wall times of accepted frames
        self.latency = deque(maxlen=200)        # s from frame arrival to forecasts published
        self.effects_latency = deque(maxlen=200)   # s from frame arrival to effects published
        self.prior_age = deque(maxlen=200)         # s between a published effects frame's tracks and its prior's
        self.agents = 0
        self.last_rejection = ""
        self.workers = [threading.Thread(target=self.forecast_work, name="forecasts", daemon=True)]
        if effects:
            self.workers.append(threading.Thread(target=self.effects_work, name="effects", daemon=True))
        if self.prior_process is not None:
            self.workers.append(threading.Thread(target=self.prior_work, name="prior", daemon=True))
        for worker in self.workers:
            worker.start()
        self.create_timer(1.0, self.on_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"model {model}, input {self.input}, effects "
                               f"{predictor.estimator if effects else 'off'}")

    # --- input -------------------------------------------------------------------------------------
    def on_cloud(self, msg: PointCloud2) -> None:
        self.accept(lambda: (msg.header, *tables.read_track_positions(msg)))

    def on_markers(self, msg: MarkerArray) -> None:
        self.accept(lambda: tables.read_marker_tracks(msg))

    def on_poses(self, msg: PoseArray) -> None:
        self.accept(lambda: (msg.header, None, tables.read_poses(msg)))

    def on_odom(self, msg: Odometry) -> None:
        p = msg.pose.pose.position
        self.odom = (common.to_sec(msg.header.stamp), p.x, p.y)

    def accept(self, read) -> None:
        """Parse a tracks message with ``read`` () -> (header, ids or None, positions) and queue its window."""
        arrival = time.perf_counter()
        self.received += 1
        try:
            header, ids, pos = read()
            if header.frame_id != self.frame_id:
                raise FrameError(f"tracks in frame {header.frame_id!r}, expected {self.frame_id!r} (no TF here)")
            stamp = common.to_sec(header.stamp)
            robot = None
            if self.odom is not None and abs(stamp - self.odom[0]) <= ODOM_MAX_AGE:
                robot = self.odom[1:]
            window = self.online.add(stamp, ids, pos, robot)
        except CausalPredictError as e:
            self.rejected += 1
            self.stale += isinstance(e, StaleFrame)
            self.last_rejection = str(e)
            self.get_logger().warning(f"rejected tracks frame: {e}", throttle_duration_sec=5.0)
            return
        self.cut += window.cut
        self.arrivals.append(arrival)
        self.to_forecast.put((window, header, arrival))

    # --- inference ---------------------------------------------------------------------------------
    def forecast_work(self) -> None:
        while (job := self.to_forecast.take()) is not None:
            window, header, arrival = job
            out_header = Header(stamp=header.stamp, frame_id=self.frame_id)
            kept: list = []              # the forecast and its encoding, for the head (with a prior worker)
            if not self.run_stage("forecast", lambda w=window, h=out_header, k=kept: self.forecast_stage(w, h, k)):
                continue
            if self.closing.is_set():
                return
            self.predicted += 1
            self.agents = len(window.ids)
            self.latency.append(time.perf_counter() - arrival)
            if self.online.effects:
                self.to_effects.put((*job, kept))
            if self.priors is not None:
                self.to_prior.put(window)

    def effects_work(self) -> None:
        while (job := self.to_effects.take()) is not None:
            window, header, arrival, kept = job
            out_header = Header(stamp=header.stamp, frame_id=self.frame_id)
            if self.priors is not None:
                self.head_effects(window, *kept, out_header, arrival)
            elif self.run_stage("effects", lambda w=window, h=out_header: self.publish_effects(
                    self.online.predict(w), h)):
                self.with_effects += 1
                self.effects_latency.append(time.perf_counter() - arrival)

    def forecast_stage(self, window, header: Header, kept: list) -> None:
        """Forecast and publish a window; with a prior worker, keep the forecast and its encoding in
        ``kept`` for the head."""
        if self.priors is None:
            result = self.online.forecast(window)
        else:
            result, encoded = self.online.forecast_encoded(window)
            kept[:] = [result, encoded]
        self.publish_forecasts(result, header)

    def head_effects(self, window, forecast, encoded, header: Header, arrival: float) -> None:
        """The effect head on the forecast pass's encoding, with the newest prior, in the effects process
        (effects worker). Before the first prior since the histories' last reset, the whole pass there,
        which computes its own; once there is one but it is too old (a slow or restarted prior process),
        no effects for this frame: the whole pass would hold the effects process as long as a prior
        takes, and the frames behind it would go without."""
        priors = self.priors
        assert priors is not None
        published: list = []        # once published: the prior the effects came from (None: the whole pass)

        def stage():                # all of it inside run_stage, so a bug here is logged, not fatal
            prior = priors.lookup(window.stamp, window.ids, window.resets)
            if prior is None and priors.holds(window.resets):
                self.prior_too_old += 1
                return
            self.without_prior += prior is None
            self.publish_effects(self.online.effects_of(window, forecast, encoded, prior), header)
            published.append(prior)
        if self.run_stage("effects", stage) and published:
            self.with_effects += 1
            self.effects_latency.append(time.perf_counter() - arrival)
            if published[0] is not None:
                self.prior_age.append(published[0].age)

    def prior_work(self) -> None:
        assert self.prior_process is not None and self.priors is not None
        while (window := self.to_prior.take()) is not None:
            def compute(w=window):
                rows = self.online.effect_agents(w)
                values = self.prior_process.prior(w.history[rows])
                self.priors.store(w.stamp, w.ids[rows], values, w.resets)
            self.run_stage("prior", compute)

    def run_stage(self, name: str, stage) -> bool:
        try:
            stage()
            return True
        except CausalPredictError as e:                # expected (the effects process died): one line
            if not self.closing.is_set():              # at shutdown, an interrupted pass is expected
                self.get_logger().error(f"{name} failed: {type(e).__name__}: {e}")
            return False
        except Exception:                              # a bug: logged with its traceback, the worker goes on
            if not self.closing.is_set():
                self.get_logger().error(f"{name} failed:\n{traceback.format_exc()}")
            return False

    def publish_forecasts(self, result, header: Header) -> None:
        if self.closing.is_set():
            return
        self.forecast_pub.publish(common.cloud(table.FORECASTS, tables.forecast_columns(result.ids, result.forecasts),
                                               header))
        common.publish_if_heard(self.markers_pub, lambda: MarkerArray(markers=self.forecast_markers_of(result, header)))

    def publish_effects(self, result, header: Header) -> None:
        if self.closing.is_set():
            return
        columns = tables.effect_columns(result.ids, result.positions, result.effects, result.category)
        self.effects_pub.publish(common.cloud(table.EFFECTS, columns, header))
        common.publish_if_heard(self.markers_pub, lambda: MarkerArray(markers=self.link_markers_of(result, header)))

    def forecast_markers_of(self, result, header: Header) -> list[Marker]:
        has = np.isfinite(result.forecasts).all((-1, -2))
        out = self.forecast_markers.deletions(header, result.ids[has])
        for i, last, f in zip(result.ids[has], result.positions[has], result.forecasts[has]):
            m = common.marker(header, "forecasts", i, Marker.LINE_STRIP, 0.08, common.color(0.1, 0.8, 0.3))
            m.points = [common.point(*last)] + [common.point(x, y) for x, y in f]
            out.append(m)
        return out

    def link_markers_of(self, result, header: Header) -> list[Marker]:
        m = common.marker(header, "causal_links", 0, Marker.LINE_LIST, 0.04, common.color(1, 0, 0))
        i, j = np.nonzero(np.nan_to_num(result.effects) >= CAUSAL_MIN)     # causal links only
        # One point message per agent and colours from a shared palette, reused by every link: built per
        # link, the markers of a 37-agent frame took half as long as its forecasts.
        at = [common.point(x, y, 0.1) for x, y in result.positions]
        m.points = [p for a, b in zip(i.tolist(), j.tolist()) for p in (at[b], at[a])]
        m.colors = [c for c in common.effect_colors(result.effects[i, j]) for _ in (0, 1)]
        out = self.link_markers.deletions(header, [0] if m.points else [])
        return out + [m] if m.points else out

    # --- diagnostics -------------------------------------------------------------------------------
    def on_diagnostics(self) -> None:
        now = time.perf_counter()
        # list(): a C-level copy, atomic under the GIL, while callbacks and workers append.
        rate = sum(1 for t in list(self.arrivals) if now - t <= 5.0) / 5.0
        values = {"input_rate_hz": round(rate, 2), "agents": self.agents, "frames_received": self.received,
                  "frames_predicted": self.predicted, "frames_skipped": self.to_forecast.skipped,
                  "frames_rejected": self.rejected, "frames_stale": self.stale, "frames_cut": self.cut,
                  "history_resets": self.online.history.resets,
                  **latency_ms("latency", list(self.latency)),
                  "frames_with_effects": self.with_effects,
                  "effect_frames_skipped": self.to_effects.skipped,
                  "effects_process_restarts": self.effects_process.restarts if self.effects_process else 0,
                  **latency_ms("effects_latency", list(self.effects_latency)),
                  "prior_passes": self.priors.stored if self.priors else 0,
                  "effect_frames_without_prior": self.without_prior,
                  "effect_frames_prior_too_old": self.prior_too_old,
                  "prior_process_restarts": self.prior_process.restarts if self.prior_process else 0,
                  **latency_ms("prior_age", list(self.prior_age)),
                  "last_rejection": self.last_rejection}
        level = DiagnosticStatus.OK if rate > 0 else DiagnosticStatus.WARN
        status = DiagnosticStatus(level=level, name="predictor_node", hardware_id="predictor",
                                  message="predicting" if rate > 0 else "no tracks input",
                                  values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        self.diag_pub.publish(DiagnosticArray(header=Header(stamp=self.get_clock().now().to_msg()), status=[status]))

    def close(self) -> None:
        """Stop the workers and the effects and prior processes while the ROS context is still valid."""
        self.closing.set()
        for mailbox in (self.to_forecast, self.to_effects, self.to_prior):
            mailbox.close()
        children = [c for c in (self.effects_process, self.prior_process) if c is not None]
        for child in children:
            child.stop()                           # a worker waiting for its pass wakes up now
        for worker in self.workers:
            worker.join(timeout=10.0)
        for child in children:
            child.close()


def latency_ms(name: str, seconds) -> dict:
    """Latency percentiles as diagnostics values: ms to 0.1, "" before the first sample."""
    return {k: "" if v is None else round(v, 1) for k, v in latency_percentiles(name, seconds).items()}


def main(args=None) -> int:
    # The forecast worker's forward pass hands the interpreter lock back and forth thousands of times;
    # with the default 5 ms switch interval, every handback can wait a whole interval behind a callback
    # thread parsing frames, and a 4 ms pass takes hundreds of ms under a fast input (measured with
    # test/test_node_robustness.py's hostile stream). A shorter interval bounds each wait.
    sys.setswitchinterval(0.0005)
    return common.main_for(PredictorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
