"""Real nodes over real DDS for the tests: node processes on the loopback profile, and a probe node.

Every test run gets a random ROS_DOMAIN_ID; waiting is always for something to happen (a peer
discovered, a message arrived), with a generous deadline, never a fixed sleep.
"""
from __future__ import annotations

import os
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor

from causal_predict_ros.dds import loopback_env, node_command
from causal_predict_ros.io import crowd, table
from causal_predict_ros.nodes.common import to_time

# One domain for the whole test run: every module's probe (this process) and the nodes it starts join it.
# (A domain per module would not work: pytest imports every module before running any, so the last
# module's os.environ would win for all the probes.)
ENV = loopback_env()
os.environ.update(ENV)

WAIT = 60.0   # s: the deadline for anything to happen on a loaded CI machine


def node_children(pid: int) -> list[int]:
    """A node's spawned child processes (the effects and prior processes; not multiprocessing's resource
    tracker)."""
    kids = [int(c) for task in Path(f"/proc/{pid}/task").glob("*") for c in (task / "children").read_text().split()]
    return [k for k in kids if b"spawn_main" in Path(f"/proc/{k}/cmdline").read_bytes()]


def child_named(pid: int, name: str) -> int:
    """The node's child process of that name (tracking/effects_process.py names them)."""
    (child,) = [k for k in node_children(pid) if Path(f"/proc/{k}/comm").read_text().strip() == name]
    return child


class NodeProcess:
    def __init__(self, module: str, env: dict, remap: dict | None = None, params_file=None, **params):
        self.proc = subprocess.Popen(node_command(module, remap, params_file, **params), env=env,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode

    def finish(self, timeout: float = WAIT) -> tuple[int, str]:
        """Wait for the process to exit by itself: (status, stderr)."""
        _, err = self.proc.communicate(timeout=timeout)
        return self.proc.returncode, err


class Probe:
    """A node in the test process that records what it hears and publishes what a test sends."""

    def __init__(self):
        self.node = rclpy.create_node("test_probe")
        self.lock = threading.Lock()
        self.heard: dict[str, list] = {}
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def listen(self, topic: str, kind) -> list:
        with self.lock:
            if topic not in self.heard:
                self.heard[topic] = []
                self.node.create_subscription(kind, topic, lambda m, t=topic: self._record(t, m), 50)
        return self.heard[topic]

    def _record(self, topic, msg):
        with self.lock:
            self.heard[topic].append((time.monotonic(), msg))

    def listen_fresh(self, topics) -> None:
        """Listen to each (topic, type), forgetting what was heard on it before."""
        for topic, kind in topics:
            self.listen(topic, kind)
            self.clear(topic)

    def messages(self, topic: str) -> list:
        with self.lock:
            return [m for _, m in self.heard.get(topic, [])]

    def clear(self, topic: str) -> None:
        with self.lock:
            self.heard[topic].clear()

    def wait_until(self, condition, what: str, timeout: float = WAIT) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return
            time.sleep(0.05)
        raise AssertionError(f"timed out waiting for {what}")

    def wait_for_subscriber(self, publisher, timeout: float = WAIT) -> None:
        self.wait_until(lambda: publisher.get_subscription_count() > 0, f"a subscriber of {publisher.topic_name}",
                        timeout)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def tracks_cloud(stamp: float, ids, positions, frame_id: str = "map"):
    """A tracks PointCloud2 (velocities zero) as a tracker would publish it."""
    from sensor_msgs.msg import PointCloud2, PointField
    from std_msgs.msg import Header
    cols = crowd.tracks_columns(ids, positions, np.zeros((len(ids), 2)))
    return table.to_message(table.pack(table.TRACKS, cols), PointCloud2, PointField,
                            Header(stamp=to_time(stamp), frame_id=frame_id))


def diagnostic(probe: Probe, node_name: str, topic: str = "/diagnostics") -> dict | None:
    """The key-values of the newest status of ``node_name`` heard on ``topic``, None before any."""
    for msg in reversed(probe.messages(topic)):
        for status in msg.status:
            if status.name == node_name:
                return {kv.key: kv.value for kv in status.values}
    return None
