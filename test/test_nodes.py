"""simulator_node and predictor_node as processes over Fast DDS on loopback: message contracts, stamps,
rates, parameter validation, recovery when the simulator restarts, malformed input."""
import os
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Pose, PoseArray
from nav_msgs.msg import Odometry
from rcl_interfaces.srv import GetParameters
from rclpy.parameter import parameter_value_to_python
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from causal_predict_ros.io import crowd, table
from causal_predict_ros.nodes.common import to_sec, to_time
from causal_predict_ros.tracking.effects_process import PRIOR_NAME
from causal_predict_ros.tracking.online import ROBOT_ID
from ros_probe import ENV, NodeProcess, child_named, diagnostic, node_children, tracks_cloud

ROOT = Path(__file__).resolve().parents[1]


def _fields(msg):
    return [(f.name, f.datatype) for f in msg.fields]


def test_simulator_and_predictor_contracts_stamps_rates_and_restart(probe):
    for topic, kind in (("/crowd/tracks", PointCloud2), ("/crowd/forecasts", PointCloud2),
                        ("/crowd/causal_effects", PointCloud2), ("/crowd/causal_effects_gt", PointCloud2),
                        ("/crowd/markers", MarkerArray), ("/diagnostics", DiagnosticArray)):
        probe.listen(topic, kind)
    sim = NodeProcess("simulator_node", ENV, rate_hz=10.0, seed=3)
    pred = NodeProcess("predictor_node", ENV, model="synthetic_ranking", use_sim_time=True)
    try:
        probe.wait_until(lambda: len(probe.messages("/crowd/causal_effects")) >= 5
                         and len(probe.messages("/crowd/causal_effects_gt")) >= 6, "effects and ground truth")
        tracks = probe.messages("/crowd/tracks")
        t0 = tracks[0]
        assert _fields(t0) == [(n, c) for n, c in table.TRACKS]
        assert (t0.height, t0.is_bigendian, t0.header.frame_id) == (1, False, "map")
        stamps = np.array([to_sec(m.header.stamp) for m in tracks])
        assert abs(np.median(np.diff(stamps)) - 0.1) < 0.02          # rate_hz 10 in stamps
        gt_stamps = np.array([to_sec(m.header.stamp) for m in probe.messages("/crowd/causal_effects_gt")])
        assert abs(np.median(np.diff(gt_stamps)) - 0.4) < 0.02       # ground truth every 0.4 s
        by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): crowd.read_tracks(m)[0] for m in tracks}
        # The predictor may hear the simulator before the probe does: check outputs of frames the probe heard.
        heard = lambda m: to_sec(m.header.stamp) >= stamps[0]  # noqa: E731
        for f in filter(heard, probe.messages("/crowd/forecasts")):
            key = (f.header.stamp.sec, f.header.stamp.nanosec)
            assert key in by_stamp                                     # the stamp of its tracks
            c = table.unpack(f, table.FORECASTS)
            assert set(c["id"]) <= set(by_stamp[key])
            assert set(c["step"]) <= set(range(1, 13))
            np.testing.assert_allclose(c["t"], c["step"] * 0.4, rtol=1e-6)
        for e in filter(heard, probe.messages("/crowd/causal_effects") + probe.messages("/crowd/causal_effects_gt")):
            assert _fields(e) == [(n, c) for n, c in table.EFFECTS]
            assert (e.header.stamp.sec, e.header.stamp.nanosec) in by_stamp
            c = table.unpack(e, table.EFFECTS)
            assert (c["agent_id"] != c["neighbor_id"]).all() and (c["effect"] >= 0).all()
            assert set(c["category"]) <= {0, 1, 2, 3}
        namespaces = {m.ns for msg in probe.messages("/crowd/markers") for m in msg.markers}
        assert {"tracks", "forecasts"} <= namespaces
        assert all(m.lifetime.sec == 0 and m.lifetime.nanosec == 0
                   for msg in probe.messages("/crowd/markers") for m in msg.markers)
        probe.wait_until(lambda: (diagnostic(probe, "predictor_node") or {}).get("effects_latency_p50_ms", "") != "",
                         "predictor diagnostics")
        diag = diagnostic(probe, "predictor_node")
        assert {"input_rate_hz", "agents", "frames_skipped", "frames_rejected", "latency_p95_ms",
                "frames_with_effects", "effect_frames_skipped", "effects_latency_p95_ms"} <= set(diag)
        assert diag["frames_rejected"] == "0" and int(diag["frames_with_effects"]) > 0

        # The simulator restarts, driving /clock from zero: time jumps back, the predictor resets and goes on.
        sim.stop()
        probe.clear("/crowd/forecasts")
        sim = NodeProcess("simulator_node", ENV, rate_hz=10.0, seed=4, publish_clock=True, real_time_factor=2.0)
        probe.wait_until(lambda: any(to_sec(m.header.stamp) < 1000 for m in probe.messages("/crowd/forecasts")),
                         "forecasts in the restarted simulator's time")
        probe.wait_until(lambda: (diagnostic(probe, "predictor_node") or {}).get("history_resets") == "1",
                         "the predictor's history reset")
    finally:
        assert sim.stop() == 0 and pred.stop() == 0          # clean shutdown on SIGTERM


def test_simulator_computes_ground_truth_only_while_it_has_a_subscriber(probe):
    # In a namespace of its own, so that no other test's subscription to the ground truth counts.
    probe.listen("/quiet/diagnostics", DiagnosticArray)
    sim = NodeProcess("simulator_node", ENV, remap={"__ns": "/quiet"}, rate_hz=10.0, seed=5, warmup=5.0)
    status = lambda: diagnostic(probe, "simulator_node", "/quiet/diagnostics") or {}  # noqa: E731
    try:
        probe.wait_until(lambda: int(status().get("ground_truth_unheard", 0)) >= 5, "ground truth due, unheard")
        assert status()["ground_truth_published"] == "0"
        probe.listen("/quiet/crowd/causal_effects_gt", PointCloud2)
        probe.wait_until(lambda: len(probe.messages("/quiet/crowd/causal_effects_gt")) >= 2, "ground truth, heard")
    finally:
        assert sim.stop() == 0


def _walkers(t, n=4):
    return np.arange(1, n + 1), np.stack([np.arange(n) * 2.0 + t, np.full(n, 0.5 * t)], -1)


def test_predictor_rejects_and_counts_malformed_frames_and_keeps_serving(probe):
    probe.listen("/crowd/forecasts", PointCloud2)
    probe.listen("/diagnostics", DiagnosticArray)
    pred = NodeProcess("predictor_node", ENV, model="synthetic_ranking", effects=False)
    pub = probe.node.create_publisher(PointCloud2, "/crowd/tracks", 10)
    try:
        probe.wait_for_subscriber(pub)
        probe.clear("/crowd/forecasts")
        t = 5000.0
        bad = 0

        def send_valid():
            nonlocal t
            t += 0.1
            pub.publish(tracks_cloud(t, *_walkers(t)))

        def nan_frame():
            ids, pos = _walkers(t + 0.05)
            pos[1, 0] = np.nan
            return tracks_cloud(t + 0.05, ids, pos)

        def duplicate_ids():
            ids, pos = _walkers(t + 0.05)
            ids[2] = ids[1]
            return tracks_cloud(t + 0.05, ids, pos)

        def truncated():
            m = tracks_cloud(t + 0.05, *_walkers(t + 0.05))
            m.data = bytes(m.data)[:-7]
            return m

        def missing_field():
            m = tracks_cloud(t + 0.05, *_walkers(t + 0.05))
            m.fields = [f for f in m.fields if f.name != "id"]
            return m

        def backwards():
            return tracks_cloud(t - 0.3, *_walkers(t - 0.3))

        # Discovery completes on each side in its own time: send until the predictor answers.
        def answered():
            send_valid()
            time.sleep(0.05)
            return any(to_sec(m.header.stamp) > 5000 for m in probe.messages("/crowd/forecasts"))
        probe.wait_until(answered, "the predictor's first forecast")
        for make in (nan_frame, duplicate_ids, truncated, missing_field, backwards):
            for _ in range(3):
                send_valid()
            pub.publish(make())
            bad += 1
            probe.wait_until(lambda: probe.messages("/crowd/forecasts")
                             and to_sec(probe.messages("/crowd/forecasts")[-1].header.stamp) >= t - 1e-6,
                             f"a forecast after {make.__name__}")
        pub.publish(tracks_cloud(t + 0.1, [], np.zeros((0, 2))))        # an empty frame is valid: nobody around
        probe.wait_until(lambda: (diagnostic(probe, "predictor_node") or {}).get("frames_rejected") == str(bad),
                         f"{bad} rejected frames in the diagnostics")
        last = probe.messages("/crowd/forecasts")[-1]
        assert set(table.unpack(last, table.FORECASTS)["id"]) <= {1, 2, 3, 4}
    finally:
        assert pred.stop() == 0


def test_posearray_input_is_associated_and_the_robot_becomes_an_agent(probe):
    probe.listen("/crowd/causal_effects", PointCloud2)
    pred = NodeProcess("predictor_node", ENV, remap={"/crowd/tracks": "/people/poses"}, model="synthetic_ranking",
                       input="posearray", robot_odom_topic="/robot/odom")
    poses = probe.node.create_publisher(PoseArray, "/people/poses", 10)
    odom = probe.node.create_publisher(Odometry, "/robot/odom", 10)
    try:
        probe.wait_for_subscriber(poses)
        probe.wait_for_subscriber(odom)
        probe.clear("/crowd/causal_effects")
        k = 0

        def send_frame_and_check():
            nonlocal k
            k += 1
            t = 7000.0 + 0.1 * k
            header = Header(stamp=to_time(t), frame_id="map")
            o = Odometry(header=header)
            o.pose.pose.position.x, o.pose.pose.position.y = 1.0 + 0.1 * k, -1.0
            odom.publish(o)
            _, pos = _walkers(t)
            msg = PoseArray(header=header)
            for x, y in pos[np.roll(np.arange(len(pos)), k)]:        # detections in a new order each frame
                pose = Pose()
                pose.position.x, pose.position.y = float(x), float(y)
                msg.poses.append(pose)
            poses.publish(msg)
            time.sleep(0.05)                                          # a sensor's pace, not a wait for a result
            heard = probe.messages("/crowd/causal_effects")
            return len(heard) > 20 and ROBOT_ID in set(table.unpack(heard[-1], table.EFFECTS)["neighbor_id"])
        probe.wait_until(send_frame_and_check, "effects with the robot as a neighbour")
        heard = probe.messages("/crowd/causal_effects")
        first, last = (set(table.unpack(m, table.EFFECTS)["agent_id"]) - {ROBOT_ID} for m in (heard[-15], heard[-1]))
        assert len(last) == 4 and first == last          # the same four walkers, whatever the order
    finally:
        assert pred.stop() == 0


@pytest.mark.parametrize("module, params, message", [
    ("simulator_node", {"scenario": "mall"}, "scenario must be one of"),
    ("simulator_node", {"rate_hz": 500.0}, "rate_hz"),
    ("predictor_node", {"input": "laserscan"}, "input must be one of"),
    ("predictor_node", {"model": "/nonexistent/model.pt"}, "no such model file"),
    ("predictor_node", {"effect_estimator": "oracle"}, "effect_estimator must be one of"),
    ("predictor_node", {"model": "synthetic_baseline", "effect_estimator": "head"}, "needs a model with an effect"),
])
def test_bad_parameters_are_one_line_errors(module, params, message):
    code, err = NodeProcess(module, ENV, **params).finish()
    assert code == 2
    assert message in err and len([line for line in err.splitlines() if "error" in line]) == 1


def test_simulator_sockets_stay_on_loopback_and_its_reset_service_answers(probe):
    sim = NodeProcess("simulator_node", ENV)
    try:
        probe.listen("/crowd/tracks", PointCloud2)
        n = len(probe.messages("/crowd/tracks"))
        probe.wait_until(lambda: len(probe.messages("/crowd/tracks")) > n + 5, "tracks from the simulator")
        out = subprocess.run(["ss", "-uanp"], capture_output=True, text=True).stdout
        mine = [line for line in out.splitlines() if f"pid={sim.proc.pid}," in line]
        assert mine, "the simulator has UDP sockets"
        for line in mine:
            local = line.split()[3]
            assert local.startswith("127.0.0.1:"), line
        client = probe.node.create_client(Trigger, "/simulator_node/reset")
        assert client.wait_for_service(timeout_sec=60)
        future = client.call_async(Trigger.Request())
        probe.wait_until(future.done, "the reset service's answer")
        assert future.result().success and "crowd reset" in future.result().message
    finally:
        sim.stop()


@pytest.mark.parametrize("module", ["simulator_node", "predictor_node"])
def test_the_launch_files_parameter_files_configure_the_nodes(probe, module):
    """config/<node>.yaml, what launch/demo.launch.py passes: every key is a parameter the node declares
    (a misspelt one would come back NOT_SET) and takes the file's value."""
    path = ROOT / "config" / f"{module.removesuffix('_node')}.yaml"
    wanted = yaml.safe_load(path.read_text())[module]["ros__parameters"]
    node = NodeProcess(module, ENV, params_file=path)
    try:
        client = probe.node.create_client(GetParameters, f"/{module}/get_parameters")
        assert client.wait_for_service(timeout_sec=60)
        future = client.call_async(GetParameters.Request(names=list(wanted)))
        probe.wait_until(future.done, f"{module}'s parameters")
        got = dict(zip(wanted, (parameter_value_to_python(v) for v in future.result().values)))
        assert got == wanted
    finally:
        assert node.stop() == 0


def test_the_effects_process_is_restarted_when_it_dies(probe):
    probe.listen("/crowd/causal_effects", PointCloud2)
    probe.listen("/diagnostics", DiagnosticArray)
    pred = NodeProcess("predictor_node", ENV, model="synthetic_ranking")
    pub = probe.node.create_publisher(PointCloud2, "/crowd/tracks", 10)
    t = 8000.0

    def effects_after(stamp):
        nonlocal t
        t += 0.1
        pub.publish(tracks_cloud(t, *_walkers(t)))
        time.sleep(0.05)
        return any(to_sec(m.header.stamp) > stamp for m in probe.messages("/crowd/causal_effects"))
    try:
        probe.wait_for_subscriber(pub)
        probe.wait_until(lambda: effects_after(8000.0), "the first effects")
        (child,) = node_children(pred.proc.pid)
        os.kill(child, 9)
        killed_at = t
        probe.wait_until(lambda: effects_after(killed_at + 0.5), "effects from a new effects process")
        probe.wait_until(lambda: (diagnostic(probe, "predictor_node") or {}).get("effects_process_restarts") == "1",
                         "the restart in the diagnostics")
        assert len(node_children(pred.proc.pid)) == 1
    finally:
        assert pred.stop() == 0


def test_an_effect_heads_prior_runs_in_a_child_and_the_head_beside_the_forecasts(probe, tmp_path):
    """A model whose effect head reads a rollout prior: the prior in a child process of its own (no torch
    there; restarted when it dies), the head in the effects process on each forecast frame's encoding,
    and effects stamped like the forecast frames they belong to."""
    import torch

    from causal_predict_ros.model import checkpoint
    from causal_predict_ros.model.autobots import Forecaster, ModelConfig
    torch.manual_seed(0)
    model_file = tmp_path / "head.pt"
    checkpoint.save(model_file, Forecaster(ModelConfig(d_model=16, heads=2, ff=32, projection=(32, 16),
                                                       social_radius=(5.0, 2.0), effect_head=16, effect_prior=1)),
                    {"method": "baseline"})
    for topic, kind in (("/crowd/forecasts", PointCloud2), ("/crowd/causal_effects", PointCloud2),
                        ("/diagnostics", DiagnosticArray)):
        probe.listen(topic, kind)
        probe.clear(topic)                          # earlier tests' nodes published there too
    pred = NodeProcess("predictor_node", ENV, model=str(model_file))
    pub = probe.node.create_publisher(PointCloud2, "/crowd/tracks", 10)
    t = 9000.0
    try:
        probe.wait_for_subscriber(pub)

        def frames_answered(after: float, count: int = 10):
            nonlocal t
            t += 0.1
            pub.publish(tracks_cloud(t, *_walkers(t)))
            time.sleep(0.1)
            return sum(to_sec(m.header.stamp) > after for m in probe.messages("/crowd/causal_effects")) >= count
        probe.wait_until(lambda: frames_answered(9000.0), "ten frames of effects")
        children = node_children(pred.proc.pid)
        assert len(children) == 2
        child = child_named(pred.proc.pid, PRIOR_NAME)
        effects = {to_sec(m.header.stamp) for m in probe.messages("/crowd/causal_effects")}
        forecasts = {to_sec(m.header.stamp) for m in probe.messages("/crowd/forecasts")}
        assert effects <= forecasts                       # each one the effects of a forecast frame
        probe.wait_until(lambda: int((diagnostic(probe, "predictor_node") or {}).get("prior_passes", 0)) >= 1,
                         "the prior passes in the diagnostics")
        os.kill(child, 9)
        killed_at = t
        # Effects go on (the newest prior while it is recent enough, then the new process's first) and the
        # prior process is started anew.
        probe.wait_until(lambda: frames_answered(killed_at + 2.0, 5), "effects after the kill")
        probe.wait_until(lambda: (diagnostic(probe, "predictor_node") or {}).get("prior_process_restarts") == "1",
                         "the restart in the diagnostics")
        assert len(node_children(pred.proc.pid)) == 2
    finally:
        assert pred.stop() == 0
