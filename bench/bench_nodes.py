"""End-to-end latency of predictor_node over loopback DDS: tracks published -> forecasts received.

For 10, 30 and 60 walkers at 10 Hz, with and without effects, this process publishes synthetic tracks
to a predictor_node process and times each forecast, and each effect matrix, against the publish time
of its tracks (same stamp, same wall clock). It also reads the node's CPU use and memory from /proc (with its child
process, which computes the effects). ``--soak S`` then runs
simulator_node and predictor_node together for S seconds (600 for the 10-minute check) and samples both
processes' memory, to show it stays flat.

    .venv/bin/python bench/bench_nodes.py [--model synthetic_ranking_present] [--agents 10 30 60] \
        [--seconds 20] [--soak 600]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from collections import OrderedDict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_labels import machine  # noqa: E402
from bench_predict import BouncingCrowd  # noqa: E402
from causal_predict_ros.dds import loopback_env, node_command  # noqa: E402

ENV = loopback_env()
os.environ.update(ENV)

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from sensor_msgs.msg import PointCloud2, PointField  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from causal_predict_ros.io import crowd as tables  # noqa: E402
from causal_predict_ros.io import table  # noqa: E402
from causal_predict_ros.nodes.common import to_time  # noqa: E402

TICKS = os.sysconf("SC_CLK_TCK")


def node(module, **params):
    return subprocess.Popen(node_command(module, **params), env=ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def tree(pid: int) -> list[int]:
    """pid and its descendants (predictor_node computes effects in a child process)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        for task in Path(f"/proc/{p}/task").glob("*"):
            children = task / "children"
            if children.exists():
                todo += [int(c) for c in children.read_text().split()]
    return out


def cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of pid and its descendants."""
    total = 0.0
    for p in tree(pid):
        fields = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
        total += (int(fields[11]) + int(fields[12])) / TICKS
    return total


def rss_mb(pid: int) -> float:
    """Resident memory of pid and its descendants."""
    total = 0.0
    for p in tree(pid):
        for line in Path(f"/proc/{p}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                total += int(line.split()[1]) / 1024
    return total


class Harness:
    OUTPUTS = {"forecasts": "/crowd/forecasts", "effects": "/crowd/causal_effects"}

    def __init__(self):
        self.node = rclpy.create_node("bench_nodes")
        self.pub = self.node.create_publisher(PointCloud2, "/crowd/tracks", 10)
        self.sent: OrderedDict[tuple, float] = OrderedDict()
        self.latency: dict[str, list[float]] = {kind: [] for kind in self.OUTPUTS}
        self.lock = threading.Lock()
        for kind, topic in self.OUTPUTS.items():
            self.node.create_subscription(PointCloud2, topic, lambda m, k=kind: self.on_output(k, m), 10)
        self.diagnostics: dict[str, str] = {}
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, 10)
        self.executor = rclpy.executors.SingleThreadedExecutor()
        self.executor.add_node(self.node)
        threading.Thread(target=self.executor.spin, daemon=True).start()

    def on_output(self, kind: str, msg):
        now = time.perf_counter()
        with self.lock:
            sent = self.sent.get((msg.header.stamp.sec, msg.header.stamp.nanosec))
            if sent is not None:
                self.latency[kind].append(now - sent)

    def on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == "predictor_node":
                self.diagnostics = {kv.key: kv.value for kv in status.values}

    def publish(self, stamp: float, ids, pos, vel):
        header = Header(stamp=to_time(stamp), frame_id="map")
        msg = table.to_message(table.pack(table.TRACKS, tables.tracks_columns(ids, pos, vel)), PointCloud2, PointField,
                               header)
        with self.lock:
            self.sent[(header.stamp.sec, header.stamp.nanosec)] = time.perf_counter()
            while len(self.sent) > 200:
                self.sent.popitem(last=False)
        self.pub.publish(msg)

    def reset(self):
        with self.lock:
            self.sent.clear()
            for lat in self.latency.values():
                lat.clear()


def walk(n: int, seconds: float, harness: Harness, rate: float = 10.0):
    """n walkers at ``rate`` Hz for ``seconds``, bouncing off the walls of the square they start in, so
    that the density (0.15 people per square metre, as in bench_predict) stays the same throughout."""
    walkers = BouncingCrowd(n, seed=n)
    t0 = 1_000_000.0 + time.time() % 1000
    start = time.perf_counter()
    k = 0
    while time.perf_counter() - start < seconds:
        harness.publish(t0 + k / rate, np.arange(1, n + 1), walkers.pos, walkers.vel)
        walkers.step(1.0 / rate)
        k += 1
        time.sleep(max(0.0, start + k / rate - time.perf_counter()))
    return k


def latency_run(harness: Harness, model: str, n: int, effects: bool, seconds: float, threads: int) -> dict:
    pred = node("predictor_node", model=model, effects=effects, threads=threads)
    try:
        deadline = time.monotonic() + 120
        while harness.pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        walk(n, 5.0, harness)                                  # warm-up: discovery, first inferences
        harness.reset()
        cpu0, t0 = cpu_seconds(pred.pid), time.perf_counter()
        frames = walk(n, seconds, harness)
        cpu = (cpu_seconds(pred.pid) - cpu0) / (time.perf_counter() - t0)
        time.sleep(1.5)                                        # the node's next diagnostics (1 Hz)
        row = {"agents": n, "effects": effects, "frames_sent": frames}
        with harness.lock:
            for kind, times in harness.latency.items():
                lat = np.array(times) * 1000
                row[f"{kind}_received"] = len(lat)
                if len(lat):
                    row[f"{kind}_latency_p50_ms"] = float(np.percentile(lat, 50))
                    row[f"{kind}_latency_p95_ms"] = float(np.percentile(lat, 95))
        row.update(predictor_cpu_cores=round(cpu, 3), predictor_rss_mb=round(rss_mb(pred.pid), 1))
        # The node's own counts, warm-up included: where frames that got no answer were dropped.
        row["node_counts"] = {k: harness.diagnostics.get(k) for k in ("frames_received", "frames_predicted",
                                                                      "frames_skipped", "frames_with_effects",
                                                                      "effect_frames_skipped")}
        # The node's own latencies (arrival to publication, /diagnostics), and whether the forecasts came
        # before the effects of the same frames: moved here from test_nodes.py, a timing, not a behaviour.
        node_latency = {k: harness.diagnostics.get(k) for k in ("latency_p50_ms", "latency_p95_ms",
                                                                "effects_latency_p50_ms", "effects_latency_p95_ms")}
        row["node_latency"] = node_latency
        if effects and node_latency["latency_p50_ms"] and node_latency["effects_latency_p50_ms"]:
            row["forecasts_p50_not_behind_effects_p50"] = (float(node_latency["latency_p50_ms"])
                                                           <= float(node_latency["effects_latency_p50_ms"]))
        return row
    finally:
        pred.terminate()
        pred.wait(30)


def soak(harness: Harness, model: str, seconds: float, every: float = 10.0) -> dict:
    # The nodes compute ground truth and markers only for a subscriber: listen, so that the soak runs them.
    for topic, kind in (("/crowd/causal_effects_gt", PointCloud2), ("/crowd/markers", MarkerArray)):
        harness.node.create_subscription(kind, topic, lambda _: None, 10)
    sim, pred = node("simulator_node", scenario="open_area"), node("predictor_node", model=model)
    samples = []
    try:
        time.sleep(10.0)                                          # start-up
        cpu0 = {p.pid: cpu_seconds(p.pid) for p in (sim, pred)}
        start = time.perf_counter()
        while time.perf_counter() - start < seconds:
            samples.append((time.perf_counter() - start, rss_mb(sim.pid), rss_mb(pred.pid)))
            time.sleep(every)
        wall = time.perf_counter() - start
        cpu = {name: round((cpu_seconds(p.pid) - cpu0[p.pid]) / wall, 3) for name, p in (("simulator", sim),
                                                                                         ("predictor", pred))}
    finally:
        for p in (sim, pred):
            p.terminate()
            p.wait(30)
    t, s_mb, p_mb = (np.array(v) for v in zip(*samples))
    half = len(t) // 2
    return {"seconds": seconds, "cpu_cores": cpu,
            "simulator_rss_mb": {"first": float(s_mb[0]), "last": float(s_mb[-1]),
                                 "slope_mb_per_min_second_half": float(np.polyfit(t[half:], s_mb[half:], 1)[0] * 60)},
            "predictor_rss_mb": {"first": float(p_mb[0]), "last": float(p_mb[-1]),
                                 "slope_mb_per_min_second_half": float(np.polyfit(t[half:], p_mb[half:], 1)[0] * 60)},
            "samples_s_simulator_mb_predictor_mb": [[round(a, 1), round(b, 1), round(c, 1)] for a, b, c in samples]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="measured seconds per configuration")
    ap.add_argument("--soak", type=float, default=0.0, help="seconds of the memory run (0: skip)")
    ap.add_argument("--no-latency", action="store_true", help="only the memory run")
    ap.add_argument("--model", default="synthetic_ranking_present", help="model file or shipped model name")
    ap.add_argument("--threads", type=int, default=2, help="the predictor's torch threads")
    ap.add_argument("--agents", type=int, nargs="+", default=[10, 30, 60], help="crowd sizes to time")
    ap.add_argument("--out", type=Path, default=Path("docs/benchmarks/nodes.json"))
    args = ap.parse_args()
    rclpy.init()
    harness = Harness()
    rows = []
    for n in () if args.no_latency else args.agents:
        for effects in (True, False):
            rows.append(latency_run(harness, args.model, n, effects, args.seconds, args.threads))
            print(json.dumps(rows[-1]), flush=True)
    result = {"machine": machine(), "input_rate_hz": 10.0, "model": args.model, "torch_threads": args.threads,
              "latency": rows}
    if args.soak > 0:
        result["soak"] = soak(harness, args.model, args.soak)
        print(json.dumps(result["soak"]), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    harness.executor.shutdown()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
