"""Marker bookkeeping: stable ids, and a DELETE for every id that vanished; the causal-link markers;
markers (and the simulator's ground truth) only for a subscriber."""
import threading
from functools import partial
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("rclpy")

from std_msgs.msg import Header  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from causal_predict_ros.nodes.common import MarkerIds, effect_color, marker  # noqa: E402


def test_vanished_ids_are_deleted_once():
    ids = MarkerIds("forecasts")
    h = Header(frame_id="map")
    assert ids.deletions(h, [1, 2, 3]) == []
    gone = ids.deletions(h, [2, 3, 4])
    assert [(m.ns, m.id, m.action) for m in gone] == [("forecasts", 1, Marker.DELETE)]
    assert ids.deletions(h, [2, 3, 4]) == []


def test_marker_ids_are_stable_and_lifetime_is_zero():
    m = marker(Header(frame_id="map"), "tracks", 0xFFFFFFFF, Marker.CYLINDER, 0.5, effect_color(0.2))
    assert m.id == 0x7FFFFFFF and m.lifetime.sec == 0 and m.lifetime.nanosec == 0
    assert effect_color(0.0).r < effect_color(1.0).r


def test_effect_colours_come_from_a_palette_close_to_each_effects_own():
    from causal_predict_ros.nodes.common import effect_colors
    effects = np.array([0.0, 0.1, 0.37, 0.5, 2.0])
    got = effect_colors(effects)
    for c, e in zip(got, effects):
        want = effect_color(e)
        assert max(abs(c.r - want.r), abs(c.g - want.g), abs(c.b - want.b), abs(c.a - want.a)) <= 0.7 / 64
    assert got[3] is got[4]                       # both saturated: one shared message


def test_causal_links_join_each_causal_neighbour_to_its_agent():
    from causal_predict_ros.nodes.predictor_node import PredictorNode
    positions = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    effects = np.array([[np.nan, 0.3, 0.01], [0.05, np.nan, np.nan], [0.6, 0.1, np.nan]])
    node = SimpleNamespace(link_markers=MarkerIds("causal_links"))
    (m,) = PredictorNode.link_markers_of(node, SimpleNamespace(positions=positions, effects=effects),
                                        Header(frame_id="map"))
    # Links (agent, neighbour) with effect >= 0.1 m, drawn neighbour -> agent: (0, 1), (2, 0), (2, 1).
    ends = [(p.x, p.y) for p in m.points]
    assert ends == [(1.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 2.0), (1.0, 0.0), (0.0, 2.0)]
    assert len(m.colors) == 6 and m.colors[2].r > m.colors[0].r > m.colors[4].r
    assert PredictorNode.link_markers_of(node, SimpleNamespace(positions=positions, effects=effects * 0),
                                         Header(frame_id="map"))[0].action == Marker.DELETE


class _Publisher:
    """A publisher's two calls the nodes make, with a settable count of matched subscribers."""

    def __init__(self, subscribers: int):
        self.subscribers, self.sent = subscribers, []

    def get_subscription_count(self) -> int:
        return self.subscribers

    def publish(self, msg) -> None:
        self.sent.append(msg)


def test_markers_are_built_and_published_only_while_someone_subscribes():
    from causal_predict_ros.nodes.predictor_node import PredictorNode
    node = SimpleNamespace(closing=threading.Event(), forecast_pub=_Publisher(1), effects_pub=_Publisher(1),
                           markers_pub=_Publisher(0), forecast_markers=MarkerIds("forecasts"),
                           link_markers=MarkerIds("causal_links"))
    node.forecast_markers_of = partial(PredictorNode.forecast_markers_of, node)
    node.link_markers_of = partial(PredictorNode.link_markers_of, node)
    result = SimpleNamespace(ids=np.array([3, 5]), positions=np.array([[0.0, 0.0], [1.0, 0.0]]),
                             forecasts=np.ones((2, 12, 2)), effects=np.array([[np.nan, 0.4], [0.0, np.nan]]),
                             category=np.zeros((2, 2), np.uint8))
    header = Header(frame_id="map")
    PredictorNode.publish_forecasts(node, result, header)
    PredictorNode.publish_effects(node, result, header)
    # The data topics always; no markers, and no marker id remembered, with nobody subscribed.
    assert len(node.forecast_pub.sent) == 1 and len(node.effects_pub.sent) == 1
    assert node.markers_pub.sent == [] and node.forecast_markers.live == set() == node.link_markers.live
    node.markers_pub.subscribers = 1
    PredictorNode.publish_forecasts(node, result, header)
    PredictorNode.publish_effects(node, result, header)
    forecasts, links = node.markers_pub.sent
    assert isinstance(forecasts, MarkerArray) and {m.id for m in forecasts.markers} == {3, 5}
    assert [(m.ns, len(m.points)) for m in links.markers] == [("causal_links", 2)]


def test_the_simulator_builds_markers_and_ground_truth_only_for_a_subscriber():
    from causal_predict_ros.nodes.simulator_node import SimulatorNode
    from causal_predict_ros.sim.live import LiveCrowd
    submitted = []
    node = SimpleNamespace(lock=threading.Lock(), crowd=LiveCrowd("open_area", 0, tick=0.4), publish_clock=False,
                           now=lambda: 1.0, frame_id="map", clock_pub=None, ground_truth=True, ticks=0, gt_every=1,
                           gt_unheard=0, gt_skipped=0, labelling=None, tracks_pub=_Publisher(1),
                           markers_pub=_Publisher(0), gt_pub=_Publisher(0), track_markers=MarkerIds("tracks"),
                           labeller=SimpleNamespace(submit=lambda *args: submitted.append(args)),
                           publish_ground_truth=None)
    node.markers = partial(SimulatorNode.markers, node)
    SimulatorNode.on_tick(node)
    # Tracks always; no markers, no marker id remembered, no ground truth started, one counted unheard.
    assert len(node.tracks_pub.sent) == 1 and node.markers_pub.sent == [] and node.track_markers.live == set()
    assert submitted == [] and node.gt_unheard == 1
    node.markers_pub.subscribers = node.gt_pub.subscribers = 1
    SimulatorNode.on_tick(node)
    (markers,) = node.markers_pub.sent
    assert {m.ns for m in markers.markers} == {"tracks"} and len(node.track_markers.live) > 0
    assert len(submitted) == 1 and node.gt_unheard == 1
