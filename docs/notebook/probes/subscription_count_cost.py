"""What the nodes' "is anyone listening" check costs (common.heard): Publisher.get_subscription_count()
on a MarkerArray publisher with no subscriber, loopback DDS, the mean of 20,000 calls.

    PYTHONPATH=. .venv/bin/python docs/notebook/probes/subscription_count_cost.py
"""
from __future__ import annotations

import os
import time

from causal_predict_ros.dds import loopback_env

os.environ.update(loopback_env())        # before rclpy loads

import rclpy  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

CALLS = 20_000


def main() -> None:
    rclpy.init()
    node = rclpy.create_node("subscription_count_cost")
    publisher = node.create_publisher(MarkerArray, "crowd/markers", 10)
    start = time.perf_counter()
    for _ in range(CALLS):
        publisher.get_subscription_count()
    print(f"{(time.perf_counter() - start) / CALLS * 1e6:.2f} us a call")
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
