"""Probe: seconds from starting predictor_node (default model, effects on) to its first diagnostics and its
first causal effects, a steady 12-person crowd published at 10 Hz from the start.

    PYTHONPATH=CHECKOUT .venv/bin/python docs/notebook/probes/node_startup.py CHECKOUT

CHECKOUT: the checkout whose node runs (its test/ros_probe.py starts it).
"""
import sys
import time

import numpy as np
import rclpy

sys.path.insert(0, sys.argv[1] + "/test")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402

from ros_probe import ENV, NodeProcess, Probe, tracks_cloud  # noqa: E402

rclpy.init()
probe = Probe()
probe.listen("/diagnostics", DiagnosticArray)
probe.listen("/crowd/causal_effects", PointCloud2)
pub = probe.node.create_publisher(PointCloud2, "/crowd/tracks", 10)
ids = np.arange(1, 13)
k = ids - 1
t0 = time.monotonic()
node = NodeProcess("predictor_node", ENV)
first_diagnostics = first_effects = None
t = 1000.0
while time.monotonic() - t0 < 90 and (first_effects is None or first_diagnostics is None):
    t += 0.1
    x = np.where(k % 2 == 0, -6 + 0.8 * (t % 15), 6 - 0.8 * (t % 15)) + 0.1 * k
    pub.publish(tracks_cloud(t, ids, np.stack([x, 0.6 * (k // 2) - 1.5], -1)))
    time.sleep(0.1)
    if first_diagnostics is None and probe.messages("/diagnostics"):
        first_diagnostics = time.monotonic() - t0
    if first_effects is None and probe.messages("/crowd/causal_effects"):
        first_effects = time.monotonic() - t0
node.stop()
print(f"first diagnostics {first_diagnostics} s, first effects {first_effects} s")
probe.close()
rclpy.try_shutdown()
