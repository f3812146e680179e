"""``causal-predict bag record`` and ``bag play`` as processes over Fast DDS on loopback: what is recorded
decodes to what was sent, a sim-time predictor follows a played bag's /clock, loops, bad input."""
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.duration import Duration
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String

from causal_predict_ros.bags import bagio
from causal_predict_ros.io import crowd
from causal_predict_ros.nodes.common import to_sec
from ros_probe import ENV, WAIT, NodeProcess, diagnostic, tracks_cloud

TRACKS = "/crowd/tracks"
CLOUD = "sensor_msgs/msg/PointCloud2"


def bag_command(*args) -> list[str]:
    return [sys.executable, "-m", "causal_predict_ros", "bag", *map(str, args)]


def start(*args) -> subprocess.Popen:
    return subprocess.Popen(bag_command(*args), env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def interrupt(proc: subprocess.Popen) -> tuple[int, str]:
    """SIGINT, then the exit status and stderr."""
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=WAIT)
    return proc.returncode, err


def read_bag(path) -> tuple[dict, dict]:
    """topic -> [(receive time ns, message)], decoded with the definitions the bag embeds (no typestore given),
    and topic -> type."""
    out: dict[str, list] = {}
    with AnyReader([path]) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
        types = {c.topic: c.msgtype for c in reader.connections}
    return out, types


def walkers(t: float, n: int = 4):
    return np.arange(1, n + 1), np.stack([np.arange(n) * 2.0 + 0.8 * t, np.full(n, 0.3 * t)], -1)


def test_record_tracks_until_sigint(probe, tmp_path):
    bag = tmp_path / "tracks"
    pub = probe.node.create_publisher(PointCloud2, TRACKS, 10)
    rec = start("record", "--out", bag, "--topics", TRACKS)
    try:
        probe.wait_for_subscriber(pub)
        sent = [1000.0 + 0.1 * k for k in range(30)]
        for t in sent:
            pub.publish(tracks_cloud(t, *walkers(t)))
            time.sleep(0.02)                                   # a tracker's pace
        assert pub.wait_for_all_acked(Duration(seconds=WAIT))  # the recorder has them all
        status, err = interrupt(rec)
    finally:
        rec.kill()
        probe.node.destroy_publisher(pub)
    assert status == 0, err
    assert "30 messages (/crowd/tracks 30)" in err.strip().splitlines()[-1]
    recorded, types = read_bag(bag)
    assert types == {TRACKS: CLOUD} and len(recorded[TRACKS]) == len(sent)
    received = [t for t, _ in recorded[TRACKS]]
    assert received == sorted(received) and abs(received[-1] / 1e9 - time.time()) < WAIT   # receive times, ns
    for t, (_, msg) in zip(sent, recorded[TRACKS]):
        ids, pos, _ = crowd.read_tracks(msg)
        want_ids, want_pos = walkers(t)
        assert abs(to_sec(msg.header.stamp) - t) < 1e-6 and msg.header.frame_id == "map"
        np.testing.assert_array_equal(ids, want_ids)
        np.testing.assert_allclose(pos, want_pos, rtol=1e-6)


def test_record_with_use_sim_time_stamps_messages_with_the_clock(probe, tmp_path):
    """A stack on simulated time: messages are stored at the /clock time they were heard at (the sim runs
    at 5000 s and up, the wall clock far from it), and none heard before the first /clock."""
    bag = tmp_path / "tracks"
    pub = probe.node.create_publisher(PointCloud2, TRACKS, 10)
    clock = probe.node.create_publisher(Clock, "/clock", 10)
    rec = start("record", "--out", bag, "--topics", TRACKS, "--use-sim-time")
    try:
        probe.wait_for_subscriber(pub)
        probe.wait_for_subscriber(clock)
        sim = [5000.0 + 0.1 * k for k in range(30)]
        for t in sim:
            clock.publish(Clock(clock=Time(sec=int(t), nanosec=int(round((t % 1) * 1e9)))))
            time.sleep(0.01)
            pub.publish(tracks_cloud(t, *walkers(t)))
            time.sleep(0.01)
        assert pub.wait_for_all_acked(Duration(seconds=WAIT))
        status, err = interrupt(rec)
    finally:
        rec.kill()
        probe.node.destroy_publisher(pub)
        probe.node.destroy_publisher(clock)
    assert status == 0, err
    recorded, _ = read_bag(bag)
    received = np.array([t for t, _ in recorded[TRACKS]]) / 1e9
    stamps = np.array([to_sec(msg.header.stamp) for _, msg in recorded[TRACKS]])
    left_out = len(sim) - len(received)             # the first few may come before the recorder hears a clock
    assert len(received) >= 25 and (not left_out or f"{left_out} heard before the first /clock" in err), err
    # Each at the clock heard just before it, or one tick off where the recorder took the two topics'
    # callbacks the other way round (the clock's came later, or its next one first: seen once, on the first
    # message, with the suite's load on the host), never at the wall clock.
    off = received - stamps
    assert np.all(np.abs(off) <= 0.1 + 1e-6) and np.mean(np.abs(off) < 1e-6) >= 0.8, off


def test_record_every_topic_and_a_best_effort_publisher_that_joins_late(probe, tmp_path):
    bag = tmp_path / "all"
    reliable = probe.node.create_publisher(String, "/bag_test/mixed", 10)
    rec = start("record", "--out", bag)
    late = None
    try:
        probe.wait_for_subscriber(reliable)                 # found without --topics, subscribed reliable
        late = probe.node.create_publisher(String, "/bag_test/mixed", qos_profile_sensor_data)
        probe.wait_for_subscriber(late)                     # the recorder re-subscribed best effort
        # Best effort has no acknowledgements: send until the recorder's summary would include some.
        for k in range(20):
            reliable.publish(String(data=f"reliable {k}"))
            late.publish(String(data=f"best effort {k}"))
            time.sleep(0.05)
        status, err = interrupt(rec)
    finally:
        rec.kill()
        for pub in (reliable, late):
            if pub is not None:
                probe.node.destroy_publisher(pub)
    assert status == 0, err
    recorded, types = read_bag(bag)
    assert types["/bag_test/mixed"] == "std_msgs/msg/String"
    data = [m.data for _, m in recorded["/bag_test/mixed"]]
    assert "reliable 19" in data and sum(d.startswith("best effort") for d in data) >= 10
    assert not any(t.startswith("/bag_test") and t != "/bag_test/mixed" for t in types)


def test_record_for_a_duration_without_messages_is_an_empty_bag(tmp_path):
    bag = tmp_path / "empty"
    began = time.monotonic()
    proc = subprocess.run(bag_command("record", "--out", bag, "--topics", "/bag_test/nobody", "--duration", 3,
                                      "--storage", "sqlite3"), env=ENV, capture_output=True, text=True, timeout=WAIT)
    assert proc.returncode == 0, proc.stderr
    assert time.monotonic() - began >= 3.0
    assert "0 messages (/bag_test/nobody 0)" in proc.stderr
    assert (bag / "metadata.yaml").is_file() and not list(tmp_path.glob(".empty.*"))   # no temp folder left
    recorded, types = read_bag(bag)
    assert recorded == {} and types == {}


def write_tracks_bag(path, seconds: float, start: float = 1000.0, rate_hz: float = 10.0) -> list[float]:
    """A bag of four walkers' tracks, header stamps = receive times; the stamps (s)."""
    stamps = [start + k / rate_hz for k in range(int(seconds * rate_hz))]
    with bagio.write_bag(path) as writer:
        conn = bagio.add_connection(writer, TRACKS, CLOUD)
        for t in stamps:
            writer.write(conn, int(round(t * 1e9)), serialize_message(tracks_cloud(t, *walkers(t))))
    return stamps


def test_play_clock_drives_a_sim_time_predictor(probe, tmp_path):
    bag = tmp_path / "walkers"
    stamps = write_tracks_bag(bag, 10.0)
    probe.listen_fresh(((TRACKS, PointCloud2), ("/crowd/forecasts", PointCloud2), ("/diagnostics", DiagnosticArray)))
    pred = NodeProcess("predictor_node", ENV, model="synthetic_ranking", use_sim_time=True, effects=False)
    try:
        probe.wait_until(lambda: diagnostic(probe, "predictor_node") is not None, "the predictor up")
        play = subprocess.run(bag_command("play", bag, "--clock", "--rate", 2), env=ENV, capture_output=True,
                              text=True, timeout=WAIT)
        assert play.returncode == 0, play.stderr
        assert play.stderr.strip().splitlines()[-1] == "bag play: 100 messages on 1 topic, 1 pass"
        # The player waits for its subscribers (up to 2 s), so normally every message arrives; on a loaded
        # machine discovery may take longer: what arrives is then the bag's tail, in order, at twice the pace.
        probe.wait_until(lambda: probe.messages(TRACKS) and to_sec(probe.messages(TRACKS)[-1].header.stamp)
                         == pytest.approx(stamps[-1]), "the last played tracks message")
        heard = [round(to_sec(m.header.stamp), 6) for m in probe.messages(TRACKS)]
        assert heard == [round(t, 6) for t in stamps[-len(heard):]]
        arrivals = [t for t, _ in probe.heard[TRACKS]]
        assert 0.03 < np.median(np.diff(arrivals)) < 0.08                # 0.1 s of bag at rate 2
        bag_stamps = {round(t, 6) for t in stamps}
        forecasts = probe.messages("/crowd/forecasts")
        assert len(forecasts) >= 5
        assert all(round(to_sec(f.header.stamp), 6) in bag_stamps for f in forecasts)

        # The predictor's clock is the bag's: its diagnostics are stamped in bag time once /clock came.
        def diagnostics_stamps():
            return [to_sec(m.header.stamp) for m in probe.messages("/diagnostics")
                    if any(s.name == "predictor_node" for s in m.status)]
        probe.wait_until(lambda: any(t > 0 for t in diagnostics_stamps()), "diagnostics in bag time")
        assert all(t == 0 or stamps[0] <= t <= stamps[-1] for t in diagnostics_stamps())
    finally:
        assert pred.stop() == 0


class _Sent:
    """A stand-in publisher: what was published, in order."""

    def __init__(self):
        self.sent = []

    def publish(self, msg):
        self.sent.append(msg)


def test_play_clock_ticks_follow_the_wall_clock_not_the_rate(tmp_path):
    """Between two messages /clock ticks at --clock-hz per wall second, whatever the rate: at rate 4 and
    40 Hz a tick is 0.1 s of bag time (at 0.01 s of bag time a tick, as before, a played ETH-UCY scene
    woke a sim-time predictor 400 times a second)."""
    import threading

    from causal_predict_ros.nodes.bag_player import Player
    bag = tmp_path / "walkers"
    stamps = write_tracks_bag(bag, 2.0, rate_hz=2.5)                    # 0.4 s apart, as ETH-UCY's frames
    tracks, clock = _Sent(), _Sent()
    with bagio.open_bag(bag) as reader:
        player = Player({c.id: tracks for c in reader.connections}, clock, 4.0, threading.Event(), 40.0)
        assert player.play(reader, reader.connections) == len(stamps)
    ticks = [to_sec(Time(sec=m.clock.sec, nanosec=m.clock.nanosec)) for m in clock.sent]
    expected = [stamps[0]] + [a + k * 0.1 for a, b in zip(stamps, stamps[1:]) for k in range(1, 5) if
                              a + k * 0.1 < b - 1e-9] + stamps[1:]
    assert ticks == pytest.approx(sorted(expected), abs=1e-6)
    assert len(ticks) == 4 * len(stamps) - 3                            # three ticks and the message, a frame


def test_play_loop_starts_again_until_sigint(probe, tmp_path):
    bag = tmp_path / "short"
    stamps = write_tracks_bag(bag, 2.0, start=2000.0)
    probe.listen(TRACKS, PointCloud2)
    probe.clear(TRACKS)
    play = start("play", bag, "--loop", "--rate", 4, "--topics", TRACKS)
    try:
        probe.wait_until(lambda: len(probe.messages(TRACKS)) >= 2 * len(stamps), "the bag played twice")
        status, err = interrupt(play)
    finally:
        play.kill()
    assert status == 0, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("bag play:") and last.endswith(", stopped")
    heard = [to_sec(m.header.stamp) for m in probe.messages(TRACKS)]
    assert set(np.round(heard, 6)) <= set(np.round(stamps, 6))
    assert sum(b < a for a, b in zip(heard, heard[1:])) >= 1            # bag time went back to the start


def test_play_skips_a_topic_without_a_python_class(tmp_path):
    bag = tmp_path / "foreign"
    store = get_typestore(Stores.ROS2_JAZZY)                  # a type of a package not installed here
    store.register(get_types_from_msg("int32 value\n", "foreign_msgs/msg/Thing"))
    with bagio.write_bag(bag) as writer:
        conn = writer.add_connection("/foreign", "foreign_msgs/msg/Thing", typestore=store)
        thing = store.types["foreign_msgs/msg/Thing"](value=7)
        writer.write(conn, 10**9, store.serialize_cdr(thing, "foreign_msgs/msg/Thing"))
    proc = subprocess.run(bag_command("play", bag), env=ENV, capture_output=True, text=True, timeout=WAIT)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines == ["bag play: warning: skipping /foreign: type foreign_msgs/msg/Thing has no Python message class "
                     "here", "bag play: 0 messages on 0 topics, 0 passes"]


def test_an_installed_custom_type_is_embedded_from_its_msg_file(tmp_path, monkeypatch):
    share = tmp_path / "prefix" / "share"
    (share / "bagtest_msgs" / "msg").mkdir(parents=True)
    (share / "bagtest_msgs" / "msg" / "Walker.msg").write_text("uint32 id\ngeometry_msgs/Point position\n")
    (share / "bagtest_msgs" / "msg" / "Crowd.msg").write_text("std_msgs/Header header\nWalker[] walkers\n")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "prefix"))
    with bagio.write_bag(tmp_path / "custom") as writer:
        conn = bagio.add_connection(writer, "/crowd", "bagtest_msgs/msg/Crowd")
    assert "MSG: bagtest_msgs/Walker" in conn.msgdef.data and "MSG: geometry_msgs/Point" in conn.msgdef.data
    with pytest.raises(bagio.BagError, match="no message definition installed"), \
            bagio.write_bag(tmp_path / "missing") as writer:
        bagio.add_connection(writer, "/x", "bagtest_msgs/msg/Missing")
    assert not (tmp_path / "missing").exists()


@pytest.mark.parametrize("args, message", [
    (["play", "{tmp}/nothing"], "no such bag"),
    (["play", "{tmp}/folder"], "not a rosbag2 bag"),
    (["play", "{tmp}/nothing", "--rate", "0"], "--rate must be > 0"),
    (["play", "{tmp}/nothing", "--clock", "--clock-hz", "-5"], "--clock-hz must be > 0 and <= 1000"),
    (["play", "{tmp}/nothing", "--clock", "--clock-hz", "inf"], "--clock-hz must be > 0 and <= 1000"),
    (["record", "--out", "{tmp}/folder"], "already exists"),
    (["record", "--out", "{tmp}/new", "--topics", "not a topic"], "not a valid topic name"),
])
def test_bad_input_is_one_line_and_status_2(tmp_path, args, message):
    folder = tmp_path / "folder"
    folder.mkdir()
    (folder / "keep.txt").write_text("not a bag")
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    proc = subprocess.run(bag_command(*(a.format(tmp=tmp_path) for a in args)), env=ENV, capture_output=True,
                          text=True, timeout=WAIT)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and message in proc.stderr
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before     # nothing touched
    assert (folder / "keep.txt").read_text() == "not a bag"
