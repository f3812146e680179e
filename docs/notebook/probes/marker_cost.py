"""What the predictor node's markers cost to build and convert, without ROS traffic: forecast markers
for 37 agents and causal-link markers for 100, 300 and 600 links, each built as the node builds them
and serialized as rclpy does before publishing (the mean of 50), on whatever core runs this.

    PYTHONPATH=. .venv/bin/python docs/notebook/probes/marker_cost.py
"""
from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np
from rclpy.serialization import serialize_message
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from causal_predict_ros.nodes.common import MarkerIds
from causal_predict_ros.nodes.predictor_node import PredictorNode

AGENTS, REPEATS = 37, 50


def mean_ms(build) -> float:
    start = time.perf_counter()
    for _ in range(REPEATS):
        serialize_message(MarkerArray(markers=build()))
    return (time.perf_counter() - start) / REPEATS * 1000


def main() -> None:
    rng = np.random.default_rng(0)
    node = SimpleNamespace(forecast_markers=MarkerIds("forecasts"), link_markers=MarkerIds("causal_links"))
    result = SimpleNamespace(ids=np.arange(AGENTS), positions=rng.normal(size=(AGENTS, 2)) * 5,
                             forecasts=rng.normal(size=(AGENTS, 12, 2)))
    header = Header(frame_id="map")
    for links in (100, 300, 600):
        effects = np.zeros((AGENTS, AGENTS))
        effects.flat[rng.choice(AGENTS * AGENTS, links, replace=False)] = 0.3
        result.effects = effects
        forecast = mean_ms(lambda: PredictorNode.forecast_markers_of(node, result, header))
        link = mean_ms(lambda: PredictorNode.link_markers_of(node, result, header))
        print(f"{links} links: forecast markers {forecast:.2f} ms, link markers {link:.2f} ms")


if __name__ == "__main__":
    main()
