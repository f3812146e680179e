"""Marker bookkeeping: stable ids, and a DELETE for every id that vanished."""
import pytest

pytest.importorskip("rclpy")

from std_msgs.msg import Header  # noqa: E402
from visualization_msgs.msg import Marker  # noqa: E402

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
