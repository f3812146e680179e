"""simulator_node alone in the dense crowd for 45 s, this process subscribed to the outputs named on the
command line (``markers``, ``gt``; none for neither), to see what each costs the node now that it builds
them only for a subscriber. Sample its CPU beside it:

    PYTHONPATH=. .venv/bin/python docs/notebook/probes/simulator_alone.py markers gt &
    sleep 2; .venv/bin/python docs/notebook/probes/cpu_share.py 20 20
"""
from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

from causal_predict_ros.dds import loopback_env, node_command

os.environ.update(loopback_env())        # before rclpy loads: loopback DDS, the nodes' domain

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

TOPICS = {"markers": ("/crowd/markers", MarkerArray), "gt": ("/crowd/causal_effects_gt", PointCloud2)}


def main() -> None:
    rclpy.init()
    node = rclpy.create_node("simulator_alone_listener")
    for name in sys.argv[1:]:
        topic, kind = TOPICS[name]
        node.create_subscription(kind, topic, lambda _: None, 10)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin)
    spinner.start()
    sim = subprocess.Popen(node_command("simulator_node", None, None, scenario="density", seed=0, rate_hz=10.0))
    time.sleep(45)
    sim.terminate()
    sim.wait(20)
    executor.shutdown()
    spinner.join()
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
