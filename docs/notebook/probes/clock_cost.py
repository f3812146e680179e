"""Probe: the predictor node's CPU spent on /clock alone. A sim-time predictor_node (no tracks) hears /clock
at each rate for SECONDS; its main process's CPU time over that span (/proc/PID/stat), per wall second and
per tick.

    PYTHONPATH=CHECKOUT .venv/bin/python docs/notebook/probes/clock_cost.py CHECKOUT [HZ ...] [--model M]
"""
import argparse
import os
import sys
import time

import rclpy

parser = argparse.ArgumentParser()
parser.add_argument("checkout")
parser.add_argument("hz", nargs="*", type=float, default=[0, 40, 400, 1000])
parser.add_argument("--model", default="synthetic_effect_head")
parser.add_argument("--seconds", type=float, default=10.0)
args = parser.parse_args()
sys.path.insert(0, args.checkout + "/test")
from builtin_interfaces.msg import Time  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from ros_probe import ENV, NodeProcess, Probe, diagnostic  # noqa: E402

TICK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK          # utime, stime


rclpy.init()
probe = Probe()
probe.listen("/diagnostics", DiagnosticArray)
clock = probe.node.create_publisher(Clock, "/clock", 10)
for hz in args.hz:
    probe.clear("/diagnostics")
    node = NodeProcess("predictor_node", ENV, model=args.model, use_sim_time=True)
    probe.wait_until(lambda: diagnostic(probe, "predictor_node") is not None, "the predictor up", timeout=120)
    probe.wait_for_subscriber(clock)
    time.sleep(2.0)                                          # start-up work done
    sim, t0 = 5000.0, time.monotonic()
    c0, ticks = cpu_seconds(node.proc.pid), 0
    while (now := time.monotonic()) - t0 < args.seconds:
        if hz > 0:
            sim = 5000.0 + (now - t0)
            clock.publish(Clock(clock=Time(sec=int(sim), nanosec=int((sim % 1) * 1e9))))
            ticks += 1
            time.sleep(max(0.0, t0 + ticks / hz - time.monotonic()))
        else:
            time.sleep(0.1)
    used = cpu_seconds(node.proc.pid) - c0
    span = time.monotonic() - t0
    node.stop()
    per_tick = f", {1e3 * used / ticks:.2f} ms a tick" if ticks else ""
    print(f"/clock {hz:g} Hz ({ticks / span:.0f} sent a second): node {used / span:.1%} of a core{per_tick}",
          flush=True)
probe.close()
rclpy.try_shutdown()
