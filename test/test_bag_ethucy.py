"""``bag from-ethucy`` and the sample bags: the ETH-UCY reader, stamps, resampling, one-line errors."""
import os
from pathlib import Path

import numpy as np
import pytest

from causal_predict_ros.bags import bagio
from causal_predict_ros.errors import UsageError
from causal_predict_ros.ethucy.files import read_scene, segments, tracks
from causal_predict_ros.io import crowd
from helpers import run_cli, run_cli_here

ROOT = Path(__file__).resolve().parents[1]
ETHUCY = ROOT.parent / "shared" / "data" / "ethucy"     # not in a user's clone: those tests skip
ZARA1 = ETHUCY / "zara1" / "test" / "crowds_zara01.txt"
OFFSET = 1000 * 10**9                                   # ns added to every annotation time
FRAME_NS = 40_000_000                                   # one frame id (0.4 s per 10)

# Two frame ranges with a jump from 20 to 600 between them; rows out of order, as nothing promises order.
SMALL = [(10, 1, 1.0, 2.0), (0, 1, 0.0, 2.0), (0, 2, 5.0, 5.0), (20, 1, 2.0, 2.5), (10, 2, 5.0, 4.0),
         (20, 2, 5.0, 3.0), (600, 3, -1.0, 0.5), (610, 3, -0.6, 0.7)]


def write_rows(path, rows):
    path.write_text("".join(f"{f:.1f}\t{p:.1f}\t{x!r}\t{y!r}\n" for f, p, x, y in rows))
    return path


def decode(bag, topic=bagio.TRACKS_TOPIC):
    """[(receive ns, header stamp ns, ids, positions, velocities)] of the tracks topic."""
    with bagio.open_bag(bag) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        out = []
        for _, t, msg in bagio.messages(reader, conns):
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            out.append((t, stamp, *crowd.read_tracks(msg)))
    return out


def one_line_error(r):
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("causal-predict: error: "), r.stderr
    return lines[0]


# -- the reader -------------------------------------------------------------------------------------------

def test_read_scene_sorts_frames_and_pedestrians_and_keeps_the_jump(tmp_path):
    scene = read_scene(write_rows(tmp_path / "s.txt", SMALL))
    assert scene.frames.tolist() == [0, 10, 20, 600, 610]
    assert [i.tolist() for i in scene.ids] == [[1, 2], [1, 2], [1, 2], [3], [3]]
    np.testing.assert_array_equal(scene.positions[1], [[1.0, 2.0], [5.0, 4.0]])
    np.testing.assert_allclose(scene.times, [0.0, 0.4, 0.8, 24.0, 24.4])
    assert [(s.start, s.stop) for s in segments(scene.frames)] == [(0, 3), (3, 5)]
    pieces = [(pid, f.tolist()) for pid, f, _ in tracks(scene)]
    assert pieces == [(1, [0, 10, 20]), (2, [0, 10, 20]), (3, [600, 610])]


def test_a_pedestrian_gone_for_a_frame_is_two_pieces(tmp_path):
    rows = [(0, 1, 0.0, 0.0), (10, 1, 1.0, 0.0), (10, 2, 0.0, 0.0), (20, 2, 0.0, 1.0), (30, 1, 3.0, 0.0)]
    scene = read_scene(write_rows(tmp_path / "s.txt", rows))
    assert [(pid, f.tolist()) for pid, f, _ in tracks(scene)] == [(1, [0, 10]), (1, [30]), (2, [10, 20])]


GOOD_ROW = "10\t1\t1.0\t2.0\n"
MALFORMED = {     # file text, the error's reason, the line it names
    "columns": (GOOD_ROW + "0\t1\t2.0\n", "expected 4 columns", 2),
    "text": (GOOD_ROW + "0\t1\tleft\t2.0\n", "not a number", 2),
    "nan": (GOOD_ROW + "0\t1\tnan\t2.0\n", "NaN or infinite", 2),
    "fraction": (GOOD_ROW + "0.5\t1\t1.0\t2.0\n", "frame id 0.5 is not an integer", 2),
    "negative": (GOOD_ROW + "0\t-3\t1.0\t2.0\n", "pedestrian id -3 is not an integer", 2),
    "twice": (GOOD_ROW + "\n10\t1\t1.5\t2.0\n", "pedestrian 1 appears twice in frame 10", 3),
    "empty": ("\n\n", "no annotations", None),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_file_is_a_one_line_error_naming_the_line(tmp_path, case):
    text, reason, line = MALFORMED[case]
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(UsageError, match=reason) as e:
        read_scene(path)
    assert "\n" not in str(e.value)
    assert str(e.value).startswith(f"{path}:{line}:" if line else f"{path}:")
    r = run_cli_here("bag", "from-ethucy", path, "--out", tmp_path / "bag")
    assert reason in one_line_error(r)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.txt"]


# -- from-ethucy ------------------------------------------------------------------------------------------

def test_bag_holds_the_file_positions_at_the_annotation_times(tmp_path):
    src = write_rows(tmp_path / "s.txt", SMALL)
    r = run_cli("bag", "from-ethucy", src, "--out", tmp_path / "bag")
    assert r.returncode == 0, r.stderr
    assert "5 messages" in r.stderr and "3 pedestrians" in r.stderr and len(r.stderr.splitlines()) == 1
    msgs = decode(tmp_path / "bag")
    frames = sorted({f for f, *_ in SMALL})
    assert [t for t, *_ in msgs] == [OFFSET + f * FRAME_NS for f in frames]     # no message inside the jump
    assert all(t == stamp for t, stamp, *_ in msgs)
    for f, (_, _, ids, pos, _) in zip(frames, msgs):
        rows = sorted((p, x, y) for g, p, x, y in SMALL if g == f)
        assert ids.tolist() == [p for p, _, _ in rows]
        np.testing.assert_array_equal(pos, np.float32([(x, y) for _, x, y in rows]))
    # Velocity: the step from the previous frame over 0.4 s; 0 at a track's first frame.
    np.testing.assert_array_equal(msgs[0][4], 0.0)
    np.testing.assert_allclose(msgs[1][4], [[2.5, 0.0], [0.0, -2.5]], rtol=1e-6)
    np.testing.assert_array_equal(msgs[3][4], 0.0)
    np.testing.assert_allclose(msgs[4][4], [[1.0, 0.5]], rtol=1e-6)
    with bagio.open_bag(tmp_path / "bag") as reader:
        (conn,) = reader.connections
        assert conn.msgtype == bagio.POINTCLOUD2 and "PointField" in conn.msgdef.data   # definition embedded


def test_rate_hz_interpolates_inside_each_track_span_only(tmp_path):
    src = write_rows(tmp_path / "s.txt", SMALL)
    r = run_cli_here("bag", "from-ethucy", src, "--out", tmp_path / "bag", "--rate-hz", 10, "--storage", "sqlite3")
    assert r.returncode == 0, r.stderr
    msgs = decode(tmp_path / "bag")
    # 0 .. 0.8 s and 24.0 .. 24.4 s every 0.1 s: 4 intervals per annotated step, none inside the jump.
    expected = [OFFSET + k * 100_000_000 for k in [*range(0, 9), *range(240, 245)]]
    assert [t for t, *_ in msgs] == expected
    assert all(t == stamp for t, stamp, *_ in msgs)
    by_time = {t: (ids, pos, vel) for t, _, ids, pos, vel in msgs}
    ids, pos, vel = by_time[OFFSET + 100_000_000]              # a quarter of the way from frame 0 to 10
    assert ids.tolist() == [1, 2]
    np.testing.assert_allclose(pos, [[0.25, 2.0], [5.0, 4.75]], rtol=1e-6)
    np.testing.assert_allclose(vel, [[2.5, 0.0], [0.0, -2.5]], rtol=1e-6)
    ids, pos, _ = by_time[OFFSET + 24 * 10**9 + 300_000_000]
    np.testing.assert_allclose(pos, [[-0.7, 0.65]], rtol=1e-6)
    for f, x, y in [(0, 0.0, 2.0), (10, 1.0, 2.0), (20, 2.0, 2.5)]:                # annotated frames exactly
        np.testing.assert_array_equal(by_time[OFFSET + f * FRAME_NS][1][0], np.float32([x, y]))


# -- bad input: one line, exit 2, nothing left behind --------------------------------------------------

def test_missing_file(tmp_path):
    r = run_cli("bag", "from-ethucy", tmp_path / "nope.txt", "--out", tmp_path / "bag")
    assert "no such file" in one_line_error(r)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("rate", ["0", "-2.5", "nan", "1000"])
def test_bad_rate(tmp_path, rate):
    src = write_rows(tmp_path / "s.txt", SMALL)
    assert "--rate-hz" in one_line_error(run_cli_here("bag", "from-ethucy", src, "--out", tmp_path / "bag",
                                                      "--rate-hz", rate))
    assert [p.name for p in tmp_path.iterdir()] == ["s.txt"]


def test_existing_out_is_left_as_it_was(tmp_path):
    src = write_rows(tmp_path / "s.txt", SMALL)
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "keep").write_text("mine")
    assert "already exists" in one_line_error(run_cli_here("bag", "from-ethucy", src, "--out", tmp_path / "bag"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag", "s.txt"]
    assert [p.name for p in (tmp_path / "bag").iterdir()] == ["keep"]


@pytest.mark.parametrize("where", ["missing_folder", "inside_a_file", "read_only_folder"])
def test_unwritable_out(tmp_path, where):
    src = write_rows(tmp_path / "s.txt", SMALL)
    ro = tmp_path / "ro"
    out = {"missing_folder": tmp_path / "no" / "such" / "bag", "inside_a_file": src / "bag",
           "read_only_folder": ro / "bag"}[where]
    if where == "read_only_folder":
        if os.geteuid() == 0:
            pytest.skip("root writes into read-only folders; the other cases cover a refused folder")
        ro.mkdir()
        ro.chmod(0o555)
    try:
        assert "cannot write here" in one_line_error(run_cli_here("bag", "from-ethucy", src, "--out", out))
        assert not ro.exists() or list(ro.iterdir()) == []
    finally:
        if ro.exists():
            ro.chmod(0o755)
    assert sorted(p.name for p in tmp_path.iterdir()) == (["ro", "s.txt"] if ro.exists() else ["s.txt"])


# -- the shipped sample bags ------------------------------------------------------------------------------

@pytest.mark.skipif(not ZARA1.is_file(), reason=f"ETH-UCY is not at {ETHUCY} (only the project's workspace has "
                                                f"it); bags/zara1_test is checked against it there")
def test_shipped_zara1_bag_is_exactly_the_annotations():
    rows = np.loadtxt(ZARA1)
    frames = np.unique(rows[:, 0]).astype(int)
    msgs = decode(ROOT / "bags" / "zara1_test")
    assert [t for t, *_ in msgs] == [OFFSET + f * FRAME_NS for f in frames]
    for f, (t, stamp, ids, pos, _) in zip(frames, msgs):
        here = rows[rows[:, 0] == f]
        here = here[np.argsort(here[:, 1])]
        assert t == stamp
        assert ids.tolist() == here[:, 1].astype(int).tolist()
        np.testing.assert_array_equal(pos, here[:, 2:].astype(np.float32))


def test_shipped_sim_bag_has_tracks_at_10_hz_and_ground_truth_every_0_4_s():
    bag = ROOT / "bags" / "sim_open_area"
    tracks_ = decode(bag)
    assert len(tracks_) == 450                              # 45 s at 10 Hz
    times = np.array([t for t, *_ in tracks_])
    assert times[0] > 0 and (np.diff(times) == 100_000_000).all()
    assert all(t == stamp and len(ids) > 0 for t, stamp, ids, *_ in tracks_)
    ids_at = {t: set(ids.tolist()) for t, _, ids, *_ in tracks_}
    with bagio.open_bag(bag) as reader:
        conns = [c for c in reader.connections if c.topic == bagio.GROUND_TRUTH_TOPIC]
        truth = [(t, msg) for _, t, msg in bagio.messages(reader, conns)]
    gt_times = np.array([t for t, _ in truth])
    assert len(truth) == 113 and (np.diff(gt_times) == 400_000_000).all() and gt_times[0] == times[0]
    for t, msg in truth:
        effects = crowd.read_effects(msg)
        assert effects and msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t
        agents = {a for pair in effects for a in pair}
        assert agents <= ids_at[t]                          # labelled agents are the tracked ones at that time
        assert {k for _, k in effects.values()} <= {0, 1, 2, 3}


@pytest.mark.parametrize("name", ["zara1_test", "sim_open_area"])
def test_sample_bags_are_small_and_documented(name):
    folder = ROOT / "bags" / name
    assert sum(f.stat().st_size for f in folder.iterdir()) < 5 * 10**6
    readme = (folder / "README.md").read_text()
    assert "tools/make_sample_bags.py" in readme
