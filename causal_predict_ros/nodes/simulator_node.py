"""simulator_node: a live ORCA crowd publishing tracks, markers and (optionally) true causal effects.

Each tick (1 / rate_hz of simulated time) advances the crowd and publishes ``/crowd/tracks``. With
``publish_clock`` the node owns simulated time: a wall-clock timer runs ticks ``real_time_factor``
times faster than real time and publishes ``/clock``, and every stamp is that simulated time (run the
rest of the stack with ``use_sim_time``). Otherwise ticks follow the node's clock. With
``ground_truth``, every 0.4 s of simulated time a worker thread re-simulates the crowd once per agent
removed from the present state and publishes ``/crowd/causal_effects_gt`` with the tick's stamp; if
the previous labelling is still running the request is skipped and counted. The ground truth is most
of the node's CPU (the dense crowd alone: 63% of a core with it, 13% without,
docs/notebook/2026-12-21-idle-markers.md), so it is computed only while the topic has a subscriber,
and markers only while ``/crowd/markers`` has one (common.publish_if_heard).
"""
from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from ..constants import FRAME_DT
from ..io import crowd as tables
from ..io import table
from ..sim.live import LiveCrowd
from ..sim.scenarios import SCENARIOS
from . import common

GT_PERIOD = FRAME_DT   # s of simulated time between ground-truth matrices: one per model step


class SimulatorNode(Node):
    def __init__(self):
        super().__init__("simulator_node")
        self.scenario = common.declare(self, "scenario", "open_area", "crowd layout", choices=SCENARIOS)
        self.seed = common.declare(self, "seed", 0, "random seed of the crowd", low=0, high=2**31 - 1)
        self.rate_hz = common.declare(self, "rate_hz", 10.0, "track publish rate (Hz of simulated time)",
                                      low=1.0, high=50.0)
        self.publish_clock = common.declare(self, "publish_clock", False,
                                            "drive /clock with simulated time (others use use_sim_time)")
        self.rtf = common.declare(self, "real_time_factor", 1.0,
                                  "simulated seconds per wall second when publish_clock is true", low=0.1, high=50.0)
        self.ground_truth = common.declare(self, "ground_truth", True,
                                           "publish counterfactual causal effects on /crowd/causal_effects_gt")
        self.frame_id = common.declare(self, "frame_id", "map", "frame of every published message")
        self.warmup = common.declare(self, "warmup", 30.0, "seconds simulated before the first tracks, past the "
                                     "start-up transient of the scenario's layout", low=0.0, high=600.0)
        self.crowd = self.new_crowd()
        self.lock = threading.Lock()
        self.tracks_pub = self.create_publisher(PointCloud2, "crowd/tracks", 10)
        self.markers_pub = self.create_publisher(MarkerArray, "crowd/markers", 10)
        self.gt_pub = self.create_publisher(PointCloud2, "crowd/causal_effects_gt", 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", 10)
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", 10) if self.publish_clock else None
        self.create_service(Trigger, "~/reset", self.on_reset)
        self.track_markers = common.MarkerIds("tracks")
        self.labeller = ThreadPoolExecutor(max_workers=1)
        self.labelling = None
        self.sim_time = None
        self.gt_every = max(1, int(round(GT_PERIOD / self.crowd.tick)))   # ticks of simulated time
        self.ticks = self.gt_published = self.gt_skipped = self.gt_unheard = 0
        self.gt_seconds = 0.0
        period = 1.0 / self.rate_hz
        if self.publish_clock:
            self.sim_time = 0.0
            self.timer = self.create_timer(period / self.rtf, self.on_tick,
                                           clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            self.timer = self.create_timer(period, self.on_tick)
        self.create_timer(1.0, self.on_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        clock = f", driving /clock at x{self.rtf:g}" if self.publish_clock else ""
        self.get_logger().info(f"{self.scenario} crowd, seed {self.seed}, {self.crowd.present.sum()} agents, "
                               f"{self.rate_hz:g} Hz{clock}")

    def now(self) -> float:
        if self.publish_clock:
            return self.sim_time
        return self.get_clock().now().nanoseconds * 1e-9

    def on_tick(self) -> None:
        with self.lock:
            self.crowd.step()
            if self.publish_clock:
                self.sim_time += self.crowd.tick
            stamp = self.now()
            header = Header(stamp=common.to_time(stamp), frame_id=self.frame_id)
            if self.clock_pub is not None:
                self.clock_pub.publish(ClockMsg(clock=header.stamp))
            ids, pos, vel = self.crowd.tracks()
            due = self.ground_truth and self.ticks % self.gt_every == 0
            # Not publish_if_heard: the matrix is computed in the labeller thread, after this tick.
            if due and not common.heard(self.gt_pub):
                due, self.gt_unheard = False, self.gt_unheard + 1
            snapshot = self.crowd.snapshot() if due else None
        self.tracks_pub.publish(common.cloud(table.TRACKS, tables.tracks_columns(ids, pos, vel), header))
        common.publish_if_heard(self.markers_pub, lambda: self.markers(header, ids, pos))
        self.ticks += 1
        if snapshot is not None:
            if self.labelling is not None and not self.labelling.done():
                self.gt_skipped += 1
            else:
                self.labelling = self.labeller.submit(self.publish_ground_truth, snapshot, header)

    def publish_ground_truth(self, snapshot, header: Header) -> None:
        start = time.perf_counter()
        gt = snapshot.ground_truth()
        self.gt_seconds = time.perf_counter() - start
        columns = tables.effect_columns(gt.ids, gt.positions, gt.effects, gt.category)
        self.gt_pub.publish(common.cloud(table.EFFECTS, columns, header))
        self.gt_published += 1

    def markers(self, header: Header, ids, pos) -> MarkerArray:
        out = self.track_markers.deletions(header, ids)
        for i, p in zip(ids, pos):
            m = common.marker(header, "tracks", i, Marker.CYLINDER, 0.6, common.color(0.2, 0.4, 1.0, 0.8))
            m.scale.z = 1.7
            m.pose.position = common.point(p[0], p[1], 0.85)
            out.append(m)
        return MarkerArray(markers=out)

    def new_crowd(self) -> LiveCrowd:
        return LiveCrowd(self.scenario, self.seed, tick=1.0 / self.rate_hz, warmup=self.warmup)

    def on_reset(self, request, response):
        with self.lock:
            self.crowd = self.new_crowd()
        response.success = True
        response.message = f"crowd reset: {int(self.crowd.present.sum())} agents"
        return response

    def on_diagnostics(self) -> None:
        values = {"ticks": self.ticks, "agents": int(self.crowd.present.sum()), "replaced": self.crowd.replaced,
                  "held_up": self.crowd.held_up,
                  "ground_truth_published": self.gt_published, "ground_truth_skipped": self.gt_skipped,
                  "ground_truth_unheard": self.gt_unheard,
                  "ground_truth_last_ms": round(self.gt_seconds * 1000, 1)}
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name="simulator_node", hardware_id="crowd",
                                  message=f"{self.scenario}, {values['agents']} agents",
                                  values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        self.diag_pub.publish(DiagnosticArray(header=Header(stamp=common.to_time(self.now())), status=[status]))

    def close(self) -> None:
        self.timer.cancel()
        self.labeller.shutdown(wait=True, cancel_futures=True)


def main(args=None) -> int:
    return common.main_for(SimulatorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
