"""predictor_node as a robot stack meets it, over Fast DDS on loopback: a hostile stream between the frames
of a valid crowd, SIGINT in the middle of an effects or prior pass, a namespace and remaps, a best-effort tracker."""
import gc
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2, PointField

from causal_predict_ros.io import table
from causal_predict_ros.nodes.common import to_sec
from causal_predict_ros.tracking.effects_process import EFFECTS_NAME, LOWEST_NICENESS, PRIOR_NAME
from ros_probe import ENV, NodeProcess, child_named, diagnostic, tracks_cloud

CROWD_IDS = np.arange(1, 13)
# The node and its child processes together. Bounded: over the hostile stream's last third, no more than
# GROWTH above their peak over its first two thirds (growth of more than about a tenth over the last 4 s; the
# queue that grew to 5.5 GB before 718f438 broke this), and under RSS_BUDGET_MB, a robot's budget. The resident
# size itself moves with numba's cache: 1,151 MB warm, 1,207 MB cold on 2026-12-20; 1,478-1,503 MB before the
# children compiled the rollout ahead of the stream (docs/benchmarks.md).
GROWTH = 0.1
RSS_BUDGET_MB = 2000


def _diagnostic(probe, topic="/diagnostics"):
    return diagnostic(probe, "predictor_node", topic) or {}


def _crowd_at(t):
    """Twelve people walking in two lanes, crossing paths near the middle."""
    k = CROWD_IDS - 1
    x = np.where(k % 2 == 0, -6.0 + 0.8 * (t % 15.0), 6.0 - 0.8 * (t % 15.0)) + 0.1 * k
    y = 0.6 * (k // 2) - 1.5
    return CROWD_IDS, np.stack([x, y], -1)


class Hostile:
    """Frames a robot stack may see between valid ones, each kind in turn."""

    def __init__(self, seed=0):
        self.rng = np.random.default_rng(seed)
        self.kinds = [self.random_bytes, self.random_fields, self.bad_numbers, self.huge_crowd, self.old_stamp,
                      self.bad_layout, self.odd_frame_id]

    def __call__(self, k, t):
        return self.kinds[k % len(self.kinds)](t)

    def random_bytes(self, t):
        m = tracks_cloud(t, *_crowd_at(t))
        m.data = self.rng.bytes(len(m.data))       # garbage ids and coordinates in a valid layout
        return m

    def random_fields(self, t):
        m = tracks_cloud(t, *_crowd_at(t))
        m.fields = [PointField(name=str(self.rng.choice(["x", "y", "id", "q"])), offset=int(self.rng.integers(0, 40)),
                               datatype=int(self.rng.integers(1, 9)), count=1) for _ in range(self.rng.integers(0, 6))]
        return m

    def bad_numbers(self, t):
        ids, pos = _crowd_at(t)
        pos[self.rng.integers(len(pos)), self.rng.integers(2)] = self.rng.choice([np.nan, np.inf, -np.inf, 1e30])
        return tracks_cloud(t, ids, pos)

    def huge_crowd(self, t):
        ids = 1000 + self.rng.choice(2**31 - 1000, 5000, replace=False)
        return tracks_cloud(t, ids, self.rng.uniform(-50, 50, (5000, 2)))

    def old_stamp(self, t):
        old = t - self.rng.uniform(1.5, 1000.0)
        return tracks_cloud(old, *_crowd_at(old))

    def bad_layout(self, t):
        m = tracks_cloud(t, *_crowd_at(t))
        if self.rng.random() < 0.5:
            m.width = int(m.width * self.rng.integers(2, 1000))
        else:
            m.point_step = int(self.rng.integers(1, 200))
        return m

    def odd_frame_id(self, t):
        return tracks_cloud(t, *_crowd_at(t), frame_id=str(self.rng.choice(["odom", "", "base_link", "map "])))


def _rss_mb(pid) -> dict[int, float]:
    """Resident size (MB) of a process and of each of its descendants (the effects and prior processes,
    multiprocessing's resource tracker)."""
    out, todo = {}, [pid]
    while todo:
        p = todo.pop()
        try:
            status = Path(f"/proc/{p}/status").read_text()
            out[p] = int(next(line.split()[1] for line in status.splitlines() if line.startswith("VmRSS"))) / 1024
            for task in Path(f"/proc/{p}/task").glob("*"):
                todo += [int(c) for c in (task / "children").read_text().split()]
        except (OSError, StopIteration):
            continue
    return out


def test_forecasts_keep_coming_through_a_hostile_stream_with_bounded_memory(probe):
    """12 s: a valid 12-person crowd at 50 Hz, a hostile frame between each two of its frames."""
    probe.listen("/crowd/forecasts", PointCloud2)
    probe.listen("/diagnostics", DiagnosticArray)
    pred = NodeProcess("predictor_node", ENV)          # default parameters and model, effects on
    pub = probe.node.create_publisher(PointCloud2, "/crowd/tracks", 10)
    samples, peaks = [], {}                          # (monotonic s, MB of them all); MB by process
    done = threading.Event()

    def sample_memory():
        while not done.is_set():
            now = _rss_mb(pred.proc.pid)
            samples.append((time.monotonic(), sum(now.values())))
            for p, mb in now.items():
                peaks[p] = max(peaks.get(p, 0.0), mb)
            time.sleep(0.1)
    sampler = threading.Thread(target=sample_memory, daemon=True)
    try:
        probe.wait_for_subscriber(pub)
        t = end = 20000.0

        def answered():
            nonlocal t
            t += 0.02
            pub.publish(tracks_cloud(t, *_crowd_at(t)))
            time.sleep(0.02)
            return any(to_sec(m.header.stamp) > end for m in probe.messages("/crowd/forecasts"))
        probe.wait_until(answered, "the predictor's first forecast")
        sampler.start()
        # Every message is made before the stream starts, so that this process only publishes during it.
        hostile, start, sent, stream = Hostile(), t, {}, []
        for k in range(600):
            t = start + 0.02 * (k + 1)
            ids, pos = _crowd_at(t)
            stream += [tracks_cloud(t, ids, pos), hostile(k, t + 0.01)]
            sent[round(t, 3)] = set(ids.tolist())
        end = t
        # This process is the stream's source: a full collection would pause it, and the frames due
        # meanwhile would go out in one burst, of which the node takes only the newest. The probe froze the
        # suite's heap (conftest.py); what this module made since is collected now and frozen with it, so
        # a collection during the stream walks only what the stream allocates (the fixture unfreezes all).
        collected = time.perf_counter()
        gc.collect()
        collected = time.perf_counter() - collected
        gc.freeze()
        behind = np.zeros(len(stream))      # s each message went out after its time
        wall0 = time.monotonic()
        for k, msg in enumerate(stream):
            behind[k] = time.monotonic() - (wall0 + 0.01 * k)
            pub.publish(msg)
            time.sleep(max(0.0, wall0 + 0.01 * (k + 1) - time.monotonic()))     # 50 Hz of each kind
        wall = time.monotonic() - wall0
        probe.wait_until(answered, "a forecast after the stream")
        probe.clear("/diagnostics")
        probe.wait_until(lambda: _diagnostic(probe), "diagnostics after the stream")
        done.set()
        sampler.join()

        # (A hostile frame can be well-formed by chance, a random layout that happens to be right: only the
        # valid frames' forecasts are checked.)
        valid = [m for m in probe.messages("/crowd/forecasts") if round(to_sec(m.header.stamp), 3) in sent]
        for m in valid:
            assert set(table.unpack(m, table.FORECASTS)["id"]) == sent[round(to_sec(m.header.stamp), 3)]
        stamps = np.array([to_sec(m.header.stamp) for m in valid])
        per_second = np.histogram(stamps, bins=12, range=(start, end))[0]
        per_two_seconds = per_second.reshape(6, 2).sum(1)
        diag = _diagnostic(probe)
        at, mb = np.array(samples).T
        early = mb[at < wall0 + 2 * wall / 3].max()
        late = mb[(at >= wall0 + 2 * wall / 3) & (at <= wall0 + wall)].max()
        behind_ms = np.round(1000 * behind.reshape(6, -1).max(1)).astype(int).tolist()     # per two seconds
        report = (f"hostile stream ({wall:.1f} s): {len(valid)} forecasts of 600 valid frames, per second of the "
                  f"stream {per_second.tolist()}, peak resident {mb.max():.0f} MB (before the stream "
                  f"{mb[at < wall0].max(initial=0):.0f}, its first two thirds {early:.0f}, its last third {late:.0f}; "
                  f"by process {peaks}), the stream's source at most {1000 * behind.max():.0f} ms behind its "
                  f"schedule (per two seconds {behind_ms} ms; its full collection before it {1000 * collected:.0f} "
                  f"ms), diagnostics {diag}")
        print(report)
        assert (per_two_seconds >= 5).all(), report       # on an idle 2-core machine: about 25 a second
        assert late <= (1 + GROWTH) * early and mb.max() < RSS_BUDGET_MB, report
        # Best effort: frames the node had no time to take are dropped by DDS (on a loaded machine about
        # half of them), so the counts are checked against what arrived.
        received = int(diag["frames_received"])
        assert int(diag["frames_rejected"]) >= received * 5 // 14     # ~6 of every 14 frames are unusable
        assert int(diag["frames_cut"]) > 0 and int(diag["frames_stale"]) > 0
        assert diag["history_resets"] == "0"
    finally:
        done.set()
        assert pred.stop() == 0


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _computing(pid: int) -> bool:
    """The process used CPU in the last 50 ms (a pass is running)."""
    before = _cpu_seconds(pid)
    time.sleep(0.05)
    return _cpu_seconds(pid) > before


@pytest.mark.parametrize("estimator, busy", [("removal", EFFECTS_NAME), ("model", PRIOR_NAME)])
def test_sigint_in_the_middle_of_a_pass_shuts_down_without_errors(probe, estimator, busy):
    """The removal pass in the effects process, or the default head's prior in the prior process (the
    long passes of either layout), interrupted by SIGINT."""
    probe.listen("/crowd/causal_effects", PointCloud2)
    probe.clear("/crowd/causal_effects")                 # the other case's node published there too
    sim = NodeProcess("simulator_node", ENV, scenario="density", publish_clock=True, real_time_factor=1.0, seed=1)
    pred = NodeProcess("predictor_node", ENV, use_sim_time=True, effect_estimator=estimator)
    try:
        probe.wait_until(lambda: len(probe.messages("/crowd/causal_effects")) >= 3, "effects of the dense crowd")
        # Every thread of each child at the lowest nice level (relative to this process's, as os.nice is),
        # the workers its warm-up started included.
        children = [EFFECTS_NAME] if estimator == "removal" else [EFFECTS_NAME, PRIOR_NAME]
        nice = min(19, os.getpriority(os.PRIO_PROCESS, 0) + LOWEST_NICENESS)
        got = {name: {os.getpriority(os.PRIO_PROCESS, int(t))
                      for t in os.listdir(f"/proc/{child_named(pred.proc.pid, name)}/task")} for name in children}
        assert got == {name: {nice} for name in children}, got
        child = child_named(pred.proc.pid, busy)
        probe.wait_until(lambda: _computing(child), f"a pass in {busy}")
        pred.proc.send_signal(signal.SIGINT)
        code, err = pred.finish()
        assert code == 0, err
        # Nothing but its start-up line: no failed publish, no un-awaited coroutine, no C++ terminate.
        assert [line for line in err.splitlines() if line.strip() and not line.startswith("[INFO]")] == [], err
    finally:
        pred.stop()
        sim.stop()


def _publish_crowd_until(probe, pub, t0: float, condition, what: str) -> None:
    """Publish the crowd at a sensor's pace (10 Hz of stamps from t0) until ``condition()`` holds."""
    t = t0

    def step():
        nonlocal t
        t += 0.1
        pub.publish(tracks_cloud(t, *_crowd_at(t)))
        time.sleep(0.05)
        return condition()
    probe.wait_until(step, what)


def test_a_namespace_and_remaps_move_every_topic(probe):
    for topic, kind in (("/robot1/crowd/causal_effects", PointCloud2), ("/planner/people", PointCloud2),
                        ("/robot1/diagnostics", DiagnosticArray)):
        probe.listen(topic, kind)
    pred = NodeProcess("predictor_node", ENV, remap={"__ns": "/robot1", "crowd/forecasts": "/planner/people"},
                       model="synthetic_ranking")
    pub = probe.node.create_publisher(PointCloud2, "/robot1/crowd/tracks", 10)
    try:
        probe.wait_for_subscriber(pub)
        _publish_crowd_until(probe, pub, 30000.0, lambda: probe.messages("/planner/people")
                             and probe.messages("/robot1/crowd/causal_effects")
                             and _diagnostic(probe, "/robot1/diagnostics"),
                             "forecasts, effects and diagnostics under /robot1 and the remap")
    finally:
        assert pred.stop() == 0


def test_a_best_effort_tracker_is_heard(probe):
    """Many perception drivers publish with the sensor-data profile (best effort)."""
    probe.listen("/crowd/forecasts", PointCloud2)
    pred = NodeProcess("predictor_node", ENV, model="synthetic_ranking", effects=False)
    pub = probe.node.create_publisher(PointCloud2, "/crowd/tracks", qos_profile_sensor_data)
    try:
        probe.wait_for_subscriber(pub)
        _publish_crowd_until(probe, pub, 40000.0, lambda: any(to_sec(m.header.stamp) > 40000.0
                                                              for m in probe.messages("/crowd/forecasts")),
                             "forecasts from best-effort tracks")
    finally:
        assert pred.stop() == 0
