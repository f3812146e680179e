"""The PointCloud2 table codec: round trips through rclpy and rosbags messages, precise errors."""
import numpy as np
import pytest

from causal_predict_ros.io import crowd, table
from causal_predict_ros.io.table import TableError


def _tracks(n=3):
    rng = np.random.default_rng(0)
    return crowd.tracks_columns(np.arange(10, 10 + n), rng.normal(size=(n, 2)), rng.normal(size=(n, 2)))


def _rclpy_cloud(columns, schema=table.TRACKS):
    from sensor_msgs.msg import PointCloud2, PointField
    from std_msgs.msg import Header
    return table.to_message(table.pack(schema, columns), PointCloud2, PointField, Header(frame_id="map"))


def test_round_trip_through_rclpy_messages():
    cols = _tracks()
    msg = _rclpy_cloud(cols)
    assert (msg.height, msg.width, msg.point_step, msg.is_bigendian) == (1, 3, 24, False)
    assert [f.name for f in msg.fields] == ["x", "y", "z", "vx", "vy", "id"]
    ids, pos, vel = crowd.read_tracks(msg)
    assert ids.tolist() == [10, 11, 12]
    np.testing.assert_allclose(pos[:, 0], cols["x"], rtol=1e-6)
    np.testing.assert_allclose(vel[:, 1], cols["vy"], rtol=1e-6)


def test_round_trip_through_rosbags_serialisation():
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    T = store.types
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=3, nanosec=5), frame_id="map")
    f = np.arange(48, dtype=float).reshape(2, 12, 2)
    msg = table.to_message(table.pack(table.FORECASTS, crowd.forecast_columns([4, 9], f)),
                           T["sensor_msgs/msg/PointCloud2"], T["sensor_msgs/msg/PointField"], header,
                           data=lambda b: np.frombuffer(b, np.uint8).copy())
    raw = store.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2")
    back = crowd.read_forecasts(store.deserialize_cdr(raw, "sensor_msgs/msg/PointCloud2"))
    assert sorted(back) == [4, 9]
    np.testing.assert_allclose(back[9], f[1])


def test_fields_are_read_by_name_in_any_order():
    cols = _tracks()
    msg = _rclpy_cloud(cols)
    msg.fields = list(reversed(msg.fields))
    assert crowd.read_tracks(msg)[0].tolist() == [10, 11, 12]


def test_effect_rows_skip_the_diagonal_and_carry_the_neighbour_position():
    eff = np.array([[np.nan, 0.3], [0.0, np.nan]])
    cols = crowd.effect_columns([7, 8], [[0, 0], [5, 1]], eff, np.array([[255, 2], [0, 255]]))
    got = crowd.read_effects(_rclpy_cloud(cols, table.EFFECTS))
    assert got[(7, 8)][1] == 2 and got[(8, 7)] == (0.0, 0)
    assert len(got) == 2 and cols["x"][0] == 5


@pytest.mark.parametrize("breakage, message", [
    (lambda m: setattr(m, "data", bytes(m.data)[:-5]), "data holds"),
    (lambda m: setattr(m, "fields", [f for f in m.fields if f.name != "id"]), "missing field 'id'"),
    (lambda m: setattr(m.fields[5], "datatype", table.FLOAT32), "field 'id' has datatype"),
    (lambda m: setattr(m, "is_bigendian", True), "big-endian"),
    (lambda m: (setattr(m, "height", 3), setattr(m, "width", 1)), "height 1"),
    (lambda m: setattr(m.fields[0], "offset", 22), "runs past point_step"),
])
def test_malformed_clouds_raise_one_error_type(breakage, message):
    msg = _rclpy_cloud(_tracks())
    breakage(msg)
    with pytest.raises(TableError, match=message):
        crowd.read_tracks(msg)


def test_pack_checks_columns():
    cols = _tracks()
    with pytest.raises(TableError, match="missing column"):
        table.pack(table.TRACKS, {k: v for k, v in cols.items() if k != "vx"})
    cols["id"] = cols["id"][:2]
    with pytest.raises(TableError, match="differ in length"):
        table.pack(table.TRACKS, cols)


def test_empty_table():
    cols = crowd.tracks_columns([], np.zeros((0, 2)), np.zeros((0, 2)))
    ids, pos, _ = crowd.read_tracks(_rclpy_cloud(cols))
    assert ids.shape == (0,) and pos.shape == (0, 2)
