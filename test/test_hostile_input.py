"""What arrives from a robot stack cannot be trusted: the table codec, the track readers and the online
path either give a valid result or one of the project's errors, and their work stays bounded."""
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from causal_predict_ros.errors import FrameError, TableError
from causal_predict_ros.io import crowd, table
from causal_predict_ros.tracking.history import StaleFrame, TrackHistory
from causal_predict_ros.tracking.online import Limits, OnlinePredictor, nearest

FIELD_NAMES = st.sampled_from(["x", "y", "z", "vx", "vy", "id", "step", "t", "agent_id", "neighbor_id", "effect",
                               "category", "intensity", "", "x "])
FIELDS = st.lists(st.builds(SimpleNamespace, name=FIELD_NAMES, offset=st.integers(-4, 64),
                            datatype=st.integers(-1, 10), count=st.integers(-1, 3)), max_size=9)
SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _cloud(fields, data, width, height=1, point_step=24, bigendian=False):
    return SimpleNamespace(fields=fields, data=data, width=width, height=height, point_step=point_step,
                           row_step=point_step * width, is_bigendian=bigendian)


@SETTINGS
@given(fields=FIELDS, data=st.binary(max_size=400), width=st.integers(0, 40), height=st.integers(0, 3),
       point_step=st.integers(0, 64), bigendian=st.booleans(),
       schema=st.sampled_from([table.TRACKS, table.FORECASTS, table.EFFECTS]))
@example(fields=[SimpleNamespace(name="x", offset=-4, datatype=table.FLOAT32, count=1)], data=bytes(48), width=2,
         height=1, point_step=24, bigendian=False, schema=table.TRACKS)     # a bag message can carry any offset
def test_any_bytes_and_any_fields_give_a_table_or_a_table_error(fields, data, width, height, point_step, bigendian,
                                                                 schema):
    msg = _cloud(fields, data, width, height, point_step, bigendian)
    try:
        columns = table.unpack(msg, schema)
    except TableError:
        return
    rows = width * height
    assert set(columns) <= {name for name, _ in schema}
    assert all(len(c) == rows for c in columns.values())


@SETTINGS
@given(fields=FIELDS, data=st.binary(max_size=400), width=st.integers(0, 40), point_step=st.integers(0, 64))
def test_the_tracks_reader_gives_tracks_or_a_table_error(fields, data, width, point_step):
    try:
        ids, pos, vel = crowd.read_tracks(_cloud(fields, data, width, point_step=point_step))
    except TableError:
        return
    assert ids.shape == (width,) and pos.shape == vel.shape == (width, 2)


@SETTINGS
@given(rows=st.lists(st.tuples(st.integers(0, 2**32 - 1), st.floats(width=32), st.floats(width=32)), max_size=20))
def test_valid_layouts_with_any_values_round_trip(rows):
    """Any values in a well-formed cloud decode exactly (NaN and inf too: rejecting them is the node's job)."""
    ids = np.array([r[0] for r in rows], np.uint32)
    pos = np.array([r[1:] for r in rows], np.float32).reshape(-1, 2)
    packed = table.pack(table.TRACKS, crowd.tracks_columns(ids, pos, np.zeros_like(pos)))
    msg = table.to_message(packed, SimpleNamespace, SimpleNamespace, None)
    got_ids, got_pos, _ = crowd.read_tracks(msg)
    assert got_ids.tolist() == ids.tolist()
    np.testing.assert_array_equal(got_pos.astype(np.float32), pos)


def _marker(marker_id, x, y, action=0):
    pose = SimpleNamespace(position=SimpleNamespace(x=x, y=y, z=0.0))
    return SimpleNamespace(id=marker_id, action=action, pose=pose, header=SimpleNamespace(frame_id="map"))


COORD = st.floats(allow_nan=True, allow_infinity=True)


@SETTINGS
@given(markers=st.lists(st.tuples(st.integers(-2**31, 2**31 - 1), COORD, COORD, st.integers(0, 3)), max_size=12),
       poses=st.lists(st.tuples(COORD, COORD), max_size=12))
def test_marker_and_pose_readers_then_the_frame_check_give_a_frame_or_a_project_error(markers, poses):
    online = OnlinePredictor(predictor=None, effects=False)
    frames = []
    try:
        _, ids, pos = crowd.read_marker_tracks(SimpleNamespace(markers=[_marker(*m) for m in markers]))
        frames.append((ids, pos))
    except TableError:
        assert not markers
    pose_msg = SimpleNamespace(poses=[SimpleNamespace(position=SimpleNamespace(x=x, y=y, z=0.0)) for x, y in poses])
    frames.append((None, crowd.read_poses(pose_msg)))
    for k, (ids, pos) in enumerate(frames):
        try:
            window = online.add(float(k), ids, pos)
        except FrameError:
            continue
        assert np.isfinite(window.history[:, -1]).all()
        assert (np.abs(window.history[:, -1]) <= online.limits.max_coordinate).all()


def test_a_position_beyond_the_bound_rejects_the_frame():
    online = OnlinePredictor(predictor=None, effects=False, limits=Limits(max_coordinate=100.0))
    with pytest.raises(FrameError, match="beyond the bound"):
        online.add(0.0, [1, 2], [[0.0, 0.0], [1e30, 0.0]])
    assert online.history.newest is None


def test_a_large_frame_keeps_the_agents_nearest_the_robot_or_the_median():
    online = OnlinePredictor(predictor=None, effects=False, limits=Limits(max_agents=3))
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [50.0, 0.0], [-40.0, 0.0], [0.5, 0.5]])
    window = online.add(0.0, np.arange(10, 16), pos)
    assert window.cut and sorted(window.ids.tolist()) == [10, 11, 15]     # nearest the median (0.75, 0)
    window = online.add(0.1, np.arange(10, 16), pos, robot=(49.0, 0.0))
    assert window.cut and sorted(window.ids.tolist()) == [11, 12, 13, 0xFFFFFFFF]   # nearest the robot, and it
    window = online.add(0.2, np.arange(10, 13), pos[:3])
    assert not window.cut and window.ids.tolist() == [10, 11, 12]


def test_nearest_keeps_order_and_count():
    rng = np.random.default_rng(0)
    pos = rng.normal(size=(50, 2)) * 10
    keep = nearest(pos, np.zeros(2), 7)
    d = np.linalg.norm(pos, axis=-1)
    assert len(keep) == 7 and (np.diff(keep) > 0).all()
    assert d[keep].max() <= np.sort(d)[6] + 1e-12


class _Recorder:
    """Stands in for the Predictor: records the histories it is asked about."""

    def __init__(self):
        self.sizes = []

    def predict(self, history, effects=True, prior=None):
        n = len(history)
        self.sizes.append(n)
        effects = np.where(np.eye(n, dtype=bool), np.nan, 0.5)
        return SimpleNamespace(forecasts=np.zeros((n, 12, 2)), effects=effects)


def test_the_removal_pass_runs_on_at_most_max_effect_agents_nearest_the_centre():
    recorder = _Recorder()
    online = OnlinePredictor(recorder, effects=True, limits=Limits(max_effect_agents=4))
    xs = np.array([0.0, 1.0, 2.0, 3.0, 30.0, 40.0])
    for k in range(3):
        window = online.add(0.4 * k, np.arange(6), np.stack([xs, np.full(6, 0.4 * k)], -1), robot=(0.0, -1.0))
    out = online.predict(window)
    assert recorder.sizes == [4]                                   # the robot and the three nearest people
    robot = window.ids.tolist().index(0xFFFFFFFF)
    near = [0, 1, 2, robot]
    assert np.isfinite(out.effects[np.ix_(near, near)][~np.eye(4, dtype=bool)]).all()
    assert np.isnan(out.effects[4:6]).all() and np.isnan(out.effects[:, 4:6]).all()
    assert np.isnan(out.forecasts[4:6]).all() and np.isfinite(out.forecasts[near]).all()


def _walk(h, times, x0=0.0):
    for t in times:
        h.update(t, [1, 2], [[x0 + t, 0.0], [x0, t]])


def test_a_stray_old_frame_is_dropped_without_touching_the_histories():
    h, clean = TrackHistory(), TrackHistory()
    times = np.round(np.arange(100.0, 104.0, 0.1), 6)
    _walk(clean, times)
    _walk(h, times[:-3])
    for stray, t in zip((3.0, 50.0, 99.5), times[-3:]):    # out-of-order deliveries, one at a time
        with pytest.raises(StaleFrame):
            h.update(stray, [1, 2], [[9.0, 9.0], [8.0, 8.0]])
        _walk(h, [t])
    assert h.resets == 0
    np.testing.assert_array_equal(h.window()[1], clean.window()[1])


def test_old_frames_between_current_ones_never_reset():
    h = TrackHistory()
    rng = np.random.default_rng(1)
    t = 1000.0
    for _ in range(200):
        t += 0.02
        _walk(h, [t])
        with pytest.raises(StaleFrame):
            h.update(t - rng.uniform(1.5, 1000.0), [3], [[0.0, 0.0]])
    assert h.resets == 0 and h.ids().tolist() == [1, 2]


def test_a_real_jump_back_resets_and_keeps_the_frames_that_confirmed_it():
    h = TrackHistory(confirm_jump=3)
    _walk(h, np.round(np.arange(100.0, 104.0, 0.1), 6))
    for t in (0.0, 0.1):
        with pytest.raises(StaleFrame):
            _walk(h, [t], x0=50.0)
    _walk(h, [0.2, 0.3], x0=50.0)
    assert h.resets == 1 and h.newest == 0.3
    _, hist = h.window()
    assert np.isfinite(hist[:, -1]).all() and hist[0, -1, 0] == pytest.approx(50.3)
    assert len(h.samples(1)) == 4                        # 0.0, 0.1, 0.2, 0.3: nothing of the new timeline lost


def test_a_stray_frame_far_ahead_is_dropped_and_a_real_jump_ahead_goes_on():
    h, clean = TrackHistory(forget_after=2.0), TrackHistory(forget_after=2.0)
    times = np.round(np.arange(100.0, 104.0, 0.1), 6)
    _walk(clean, times)
    _walk(h, times[:-1])
    with pytest.raises(StaleFrame, match="far ahead"):
        h.update(1e6, [77], [[0.0, 0.0]])                   # one frame from a broken clock
    _walk(h, times[-1:])
    assert h.resets == 0 and h.ids().tolist() == [1, 2]
    np.testing.assert_array_equal(h.window()[1], clean.window()[1])
    for t in (500.0, 500.1):                                # the stream really resumes later on
        with pytest.raises(StaleFrame):
            _walk(h, [t])
    _walk(h, [500.2])
    assert h.resets == 1 and h.newest == 500.2 and len(h.samples(1)) == 3


def test_fresh_ids_cannot_grow_the_track_store_without_bound():
    h = TrackHistory(max_tracks=50)
    rng = np.random.default_rng(2)
    for k in range(100):
        ids = rng.choice(2**32, 20, replace=False)
        h.update(0.02 * k, ids, rng.uniform(-50, 50, (20, 2)))
    assert len(h) == 50
    assert set(h.newest_ids.tolist()) <= set(h.ids().tolist())         # the newest frame's agents are kept


def test_a_refused_posearray_frame_leaves_the_association_as_it_was():
    online = OnlinePredictor(predictor=None, effects=False)
    first = online.add(10.0, None, [[0.0, 0.0], [3.0, 0.0]]).ids
    before = online.associator.snapshot()
    with pytest.raises(StaleFrame):
        online.add(9.95, None, [[0.0, 0.0], [3.0, 0.0], [7.0, 7.0]])       # delivered late
    assert online.associator.next_id == before[-1] and len(online.associator.ids) == len(before[2])
    assert online.add(10.1, None, [[0.1, 0.0], [3.1, 0.0]]).ids.tolist() == first.tolist()


def test_the_association_remembers_at_most_max_tracks():
    online = OnlinePredictor(predictor=None, effects=False, limits=Limits(max_agents=5))
    rng = np.random.default_rng(3)
    for k in range(40):                                   # 5 new people every frame, far apart
        online.add(0.02 * k, None, rng.uniform(-1000, 1000, (5, 2)))
    assert len(online.associator.ids) == 50


def test_a_marker_array_takes_the_stamp_of_its_first_add_marker():
    delete_all = SimpleNamespace(id=0, action=3, pose=None, header=SimpleNamespace(frame_id="map", stamp=0))
    header, ids, pos = crowd.read_marker_tracks(SimpleNamespace(markers=[delete_all, _marker(4, 1.0, 2.0)]))
    assert header is not delete_all.header and ids.tolist() == [4] and pos.tolist() == [[1.0, 2.0]]
