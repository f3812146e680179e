"""bag convert: every track format and both storages give the same windows, labels come from the
recorded ground truth, the output trains and evaluates, and bad input is one line with nothing left."""
import json

import numpy as np
import pytest

from bag_formats import FORMATS, typestore, write_crowd
from causal_predict_ros.bags.convert import convert
from causal_predict_ros.bags.evaluate import evaluate
from causal_predict_ros.io import crowd, table
from causal_predict_ros.sim import dataset
from causal_predict_ros.sim.scene_set import PresentRemoval, load_scenes
from helpers import run_cli, run_cli_here

T0 = 1000.0


def crowd_frames(seconds=20.0, hz=10.0, n=6):
    """n walkers at hz; walker 3 leaves after 12 s, walker 7 arrives at 5 s."""
    frames = []
    for k in range(int(seconds * hz)):
        t = T0 + k / hz
        ids = np.arange(1, n + 2)
        pos = np.stack([np.arange(n + 1) * 1.5 + 0.8 * (t - T0), np.sin(0.3 * (t - T0) + np.arange(n + 1))], -1)
        keep = ~(((ids == 3) & (t - T0 > 12)) | ((ids == n + 1) & (t - T0 < 5)))
        frames.append((t, ids[keep], pos[keep]))
    return frames


def _trajectories(folder):
    s = load_scenes(folder)
    return np.concatenate([s.past, s.future], 2), s


SCORES = ("scored", "ade", "fde", "cv_ade", "cv_fde")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ref")
    write_crowd(folder / "bag", "sensor_msgs/msg/PointCloud2", crowd_frames())
    stats = convert(folder / "bag", folder / "data", progress=False)
    return _trajectories(folder / "data")[0], stats, evaluate(folder / "bag", "synthetic_ranking", progress=False)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
@pytest.mark.parametrize("fmt", FORMATS)
def test_every_format_and_storage_gives_the_same_windows(tmp_path, reference, fmt, storage):
    ref, ref_stats, ref_scores = reference
    write_crowd(tmp_path / "bag", fmt, crowd_frames(), storage=storage, jitter_s=0.03, seed=len(fmt))
    stats = convert(tmp_path / "bag", tmp_path / "data", progress=False)
    scores = evaluate(tmp_path / "bag", "synthetic_ranking", progress=False)
    assert ref_scores["scored"] > 50
    for key in SCORES:
        assert scores[key] == pytest.approx(ref_scores[key], abs=1e-5), key
    traj, scenes = _trajectories(tmp_path / "data")
    assert stats["format"] == fmt.split("#")[0] and stats["topic"] == "/crowd/tracks"
    assert (stats["windows"], stats["scenes"], stats["agents"]) == (ref_stats["windows"], ref_stats["scenes"], 7)
    np.testing.assert_allclose(traj, ref, atol=1e-5)            # NaN where unobserved, in the same places
    assert scenes.effects is None and scenes.cf is None          # no ground truth in this bag


def test_windows_resample_the_tracks_onto_the_grid(reference):
    traj, stats, _ = reference
    assert stats["time_span"][0] == pytest.approx(T0) and stats["duration_s"] == pytest.approx(19.9)
    assert traj.shape[1:] == (7, 20, 2) and np.isfinite(traj[:, 0]).all()     # the ego, complete
    first = traj[0, 0]                                            # ego 1 (slot order: the window's ids)
    t = T0 + 0.4 * np.arange(20)
    np.testing.assert_allclose(first[:, 0], 0.8 * (t - T0), atol=1e-5)
    # walker 3 leaves at 12 s: windows past it hold it NaN after, never an invented position
    # every grid point up to the last frame makes a window (those of the last second once the bag ends)
    assert np.isnan(traj).any() and stats["windows"] == int((19.9 - 19 * 0.4) / 0.4 + 1e-9) + 1


def _train(tmp_path, data, method, out):
    """One epoch of a tiny model on a converted folder, through the command line."""
    cfg = tmp_path / f"{method}.yaml"
    cfg.write_text(f"method: {method}\ntrain_data: {data}\nval_data: {data}\nepochs: 1\nbatch_size: 8\nthreads: 1\n")
    return run_cli_here("train", "--config", cfg, "--out", out, "--quiet",
                        "--set", 'model={"d_model": 16, "heads": 2, "ff": 32, "projection": [32, 16]}')


def _ground_truth(frames, delay=0.0, offset=0.0):
    """An effect table every 0.4 s: effect of j on i = 0.1 j + 0.01 i, category by that size."""
    store = typestore()
    T = store.types
    out = []
    for t, ids, pos in frames:
        if round((t - T0 - offset) * 10) % 4:
            continue
        i, j = np.meshgrid(ids, ids, indexing="ij")
        eff = (0.1 * j + 0.01 * i).astype(float)
        np.fill_diagonal(eff, np.nan)
        cat = np.where(eff >= 0.1, 2, 1).astype(np.uint8)
        sec = int(np.floor(t))
        header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=sec, nanosec=int(round((t - sec) * 1e9))), frame_id="map")
        cols = crowd.effect_columns(ids, pos, eff, cat)
        msg = table.to_message(table.pack(table.EFFECTS, cols), T["sensor_msgs/msg/PointCloud2"],
                               T["sensor_msgs/msg/PointField"], header, data=lambda b: np.frombuffer(b, np.uint8))
        out.append(("/crowd/causal_effects_gt", "sensor_msgs/msg/PointCloud2", t + delay, msg))
    return out


def test_recorded_ground_truth_labels_the_windows(tmp_path):
    frames = crowd_frames()
    write_crowd(tmp_path / "bag", "sensor_msgs/msg/PointCloud2", frames, extra=_ground_truth(frames))
    stats = convert(tmp_path / "bag", tmp_path / "data", progress=False)
    assert stats["labelled"]
    traj, scenes = _trajectories(tmp_path / "data")
    ids = dataset.scenes_of_windows(dict(np.load(sorted((tmp_path / "data").glob("shard_*.npz"))[0])))["ids"]
    s = 0
    here = np.flatnonzero(np.isfinite(traj[s, :, 7]).all(-1))     # at the last observed point: in the table
    assert len(here) >= 5 and not np.isfinite(scenes.effects[s, :, ~np.isin(np.arange(7), here)]).any()
    for a in here:
        for b in here:
            if a != b:
                assert scenes.effects[s, a, b] == pytest.approx(0.1 * ids[s, b] + 0.01 * ids[s, a], abs=1e-6)
    assert np.isnan(np.diag(scenes.effects[s])).all()
    # the counterfactual pasts: the factual past without each agent
    assert np.isnan(scenes.cf[s, 1, 1]).all() and np.allclose(scenes.cf[s, 1, 0, :8], traj[s, 0, :8])
    assert json.loads((tmp_path / "data" / "manifest.json").read_text())["removal"] == "present"
    # and a regulariser trains on them
    r = _train(tmp_path, tmp_path / "data", "ranking", tmp_path / "run")
    assert r.returncode == 0, r.stderr[-2000:]
    with open(tmp_path / "run" / "metrics.csv") as f:
        row = f.read().splitlines()[1].split(",")
    assert float(row[3]) > 0                              # reg_loss: ranking pairs were found and scored


def test_a_converted_bag_evaluates_and_trains_with_the_prediction_loss(tmp_path, reference):
    write_crowd(tmp_path / "bag", "sensor_msgs/msg/PointCloud2", crowd_frames())
    assert run_cli_here("bag", "convert", tmp_path / "bag", "--out", tmp_path / "data", "--quiet").returncode == 0
    r = run_cli_here("eval", "--model", "synthetic_ranking", "--data", tmp_path / "data", "--json", tmp_path / "e.json")
    assert r.returncode == 0, r.stderr
    metrics = json.loads((tmp_path / "e.json").read_text())
    assert metrics["ade"] > 0 and metrics["ace"] is None and metrics["ace_dc"] is None
    r = _train(tmp_path, tmp_path / "data", "baseline", tmp_path / "run")
    assert r.returncode == 0, r.stderr[-2000:]
    r = _train(tmp_path, tmp_path / "data", "ranking", tmp_path / "run2")
    assert r.returncode == 2 and "no causal labels" in r.stderr


@pytest.mark.parametrize("case", ["missing", "empty", "not_a_bag", "truncated", "no_tracks", "exists", "unwritable"])
def test_bad_input_is_one_line_and_leaves_nothing(tmp_path, case):
    bag, out = tmp_path / "bag", tmp_path / "out"
    if case == "empty":
        bag.mkdir()
    elif case == "not_a_bag":
        bag.mkdir()
        (bag / "metadata.yaml").write_text("this: is not a bag\n")
    elif case in ("truncated", "no_tracks", "exists", "unwritable"):
        frames = crowd_frames(seconds=12)
        write_crowd(bag, "sensor_msgs/msg/PointCloud2", frames, topic="/camera/points" if case == "no_tracks" else
                    "/crowd/tracks")
        if case == "truncated":
            data = next(bag.glob("*.mcap"))
            data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
        if case == "exists":
            out.mkdir()
        if case == "unwritable":
            out = tmp_path / "no" / "such" / "folder"
    r = run_cli_here("bag", "convert", bag, "--out", out, "--quiet")
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith("causal-predict: error:"), r.stderr
    assert not out.exists() or case == "exists"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]     # no temporary folder left


def test_malformed_messages_in_a_good_bag_are_skipped_and_counted(tmp_path, reference):
    _, ref_stats, _ = reference
    store = typestore()
    T = store.types
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=1005, nanosec=50_000_000),
                                      frame_id="map")
    broken = T["sensor_msgs/msg/PointCloud2"](header=header, height=1, width=3, fields=[], is_bigendian=False,
                                              point_step=24, row_step=72, data=np.zeros(10, np.uint8), is_dense=True)
    write_crowd(tmp_path / "bag", "sensor_msgs/msg/PointCloud2", crowd_frames(),
                extra=[("/crowd/tracks", "sensor_msgs/msg/PointCloud2", 1005.05, broken)])
    stats = convert(tmp_path / "bag", tmp_path / "data", progress=False)
    assert stats["malformed_messages"] == 1 and stats["windows"] == ref_stats["windows"]


def test_a_type_the_bag_does_not_define_is_one_line(tmp_path):
    from causal_predict_ros.bags.bagio import write_bag
    with write_bag(tmp_path / "bag") as writer:
        conn = writer.add_connection("/people", "pedsim_msgs/msg/AgentStates", msgdef="", rihs01="RIHS01_" + "0" * 64)
        writer.write(conn, 1, b"\x00\x01\x00\x00")
    r = run_cli("bag", "convert", tmp_path / "bag", "--out", tmp_path / "out", "--topic", "/people")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("offset, delay", [(0.1, 0.0), (0.3, 0.0), (0.0, 5.0)])
def test_windows_lie_on_the_ground_truths_grid_and_wait_for_late_labels(tmp_path, offset, delay):
    """Labels every 0.4 s starting off the first frame (a recording started between two labels), or
    received seconds after their stamp (the simulator labels in a worker): every window is labelled."""
    frames = crowd_frames()
    write_crowd(tmp_path / "bag", "sensor_msgs/msg/PointCloud2", frames,
                extra=_ground_truth(frames, delay=delay, offset=offset))
    stats = convert(tmp_path / "bag", tmp_path / "data", progress=False)
    assert stats["windows"] > 20 and stats["labelled_windows"] == stats["windows"]
    stamps = np.load(sorted((tmp_path / "data").glob("shard_*.npz"))[0])["stamp"]
    np.testing.assert_allclose((stamps - T0 - offset) / 0.4, np.round((stamps - T0 - offset) / 0.4), atol=1e-6)


def test_windows_load_as_one_scene_per_complete_agent():
    """Stored once, a window becomes a scene per complete agent: that agent first, the others after it
    in their order, effects reordered alike; the counterfactual past without j is the factual one without j."""
    rng = np.random.default_rng(0)
    traj = rng.normal(size=(2, 4, 20, 2)).astype(np.float32)
    traj[0, 1, :3] = np.nan                                   # window 0: agent 1 starts late
    traj[1, 3] = np.nan                                       # window 1: three agents and an empty slot
    complete = np.isfinite(traj[..., 0]).all(-1)
    effects = rng.random((2, 4, 4)).astype(np.float32)
    windows = {"trajectories": traj, "present": np.isfinite(traj[:, :, :8, 0]).any(-1), "complete": complete,
               "ids": np.array([[5, 6, 7, 8], [5, 6, 7, -1]]), "stamp": np.array([1.0, 2.0]),
               "effects": effects, "category": (effects > 0.5).astype(np.uint8)}
    scenes = dataset.scenes_of_windows(windows)
    expected = [(0, [0, 1, 2, 3]), (0, [2, 0, 1, 3]), (0, [3, 0, 1, 2]), (1, [0, 1, 2, 3]), (1, [1, 0, 2, 3]),
                (1, [2, 0, 1, 3])]
    assert len(scenes["present"]) == len(expected)
    for s, (w, order) in enumerate(expected):
        np.testing.assert_array_equal(scenes["trajectories"][s], traj[w][order])
        np.testing.assert_array_equal(scenes["ids"][s], windows["ids"][w][order])
        np.testing.assert_array_equal(scenes["effects"][s], effects[w][np.ix_(order, order)])
        assert scenes["stamp"][s] == windows["stamp"][w]
    np.testing.assert_array_equal(scenes["direct"], scenes["category"] == 2)
    cf = PresentRemoval(scenes["trajectories"])
    got = cf[np.array([0, 4]), np.array([1, 2]), :, :8]
    for k, (s, j) in enumerate([(0, 1), (4, 2)]):
        want = scenes["trajectories"][s, :, :8].copy()
        want[j] = np.nan
        np.testing.assert_array_equal(got[k], want)
    assert np.isnan(cf[3, 1][:, 8:]).all() and np.isnan(cf[3, 1][1]).all() and len(cf[np.arange(2)]) == 2
    np.testing.assert_array_equal(cf[4], cf[np.full(4, 4), np.arange(4)])          # one scene, every removal


def test_an_agent_that_leaves_keeps_its_observed_future(tmp_path):
    write_crowd(tmp_path / "bag", "sensor_msgs/msg/PointCloud2", crowd_frames())
    convert(tmp_path / "bag", tmp_path / "data", progress=False)
    shard = np.load(sorted((tmp_path / "data").glob("shard_*.npz"))[0])
    checked = 0
    for s in np.flatnonzero((shard["stamp"] > T0 + 8) & (shard["stamp"] < T0 + 11.5)):
        row = list(shard["ids"][s]).index(3)                     # walker 3 leaves after 12 s
        times = shard["stamp"][s] + 0.4 * np.arange(-7, 13)
        seen = np.isfinite(shard["trajectories"][s, row]).all(-1)
        np.testing.assert_array_equal(seen, times <= T0 + 12 + 1e-6)
        checked += 1
    assert checked > 5


def test_sigterm_in_the_middle_of_a_convert_leaves_nothing(tmp_path):
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path
    bag = Path(__file__).resolve().parents[1] / "bags" / "zara1_test"
    # The sample converts in well under a second: each frame is slowed down, so that the signal surely
    # comes while the output is being written.
    slow = ("import sys, time; from causal_predict_ros.bags import windows; add = windows.WindowBuilder.add; "
            "windows.WindowBuilder.add = lambda self, *a: (time.sleep(0.01), add(self, *a))[1]; "
            "from causal_predict_ros.cli.main import main; sys.exit(main(sys.argv[1:]))")
    proc = subprocess.Popen([sys.executable, "-c", slow, "bag", "convert", str(bag), "--out",
                             str(tmp_path / "out"), "--quiet"], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not any(p.name.startswith(".out.") for p in tmp_path.iterdir()):
        assert proc.poll() is None and time.monotonic() < deadline, "the convert never started writing"
        time.sleep(0.01)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert list(tmp_path.iterdir()) == []


def test_a_second_type_on_the_track_topic_is_not_read(tmp_path):
    """The reading process reads the connection convert chose, not every connection of its topic."""
    from bag_formats import _message
    from causal_predict_ros.bags.bagio import write_bag
    store = typestore()
    with write_bag(tmp_path / "bag") as w:
        tracks = w.add_connection("/crowd/tracks", "sensor_msgs/msg/PointCloud2", typestore=store)
        text = w.add_connection("/crowd/tracks", "std_msgs/msg/String", typestore=store)
        for t, ids, pos in crowd_frames():
            w.write(tracks, int(t * 1e9), bytes(store.serialize_cdr(
                _message(store, "sensor_msgs/msg/PointCloud2", t, ids, pos), "sensor_msgs/msg/PointCloud2")))
            w.write(text, int(t * 1e9) + 1, bytes(store.serialize_cdr(store.types["std_msgs/msg/String"](data="x"),
                                                                       "std_msgs/msg/String")))
    stats = convert(tmp_path / "bag", tmp_path / "data", progress=False)
    assert stats["windows"] > 20 and stats["malformed_messages"] == 0


def test_a_bug_in_the_reading_process_keeps_its_traceback(tmp_path, monkeypatch):
    """Not the bag's fault, so not a one-line BagError: the caller gets the reading process's traceback."""
    from causal_predict_ros.bags import formats
    write_crowd(tmp_path / "bag", "sensor_msgs/msg/PointCloud2", crowd_frames())

    def broken(msgtype, msg):
        raise ValueError("a bug")
    monkeypatch.setattr(formats, "read_frame", broken)          # the forked reader has it too
    with pytest.raises(RuntimeError, match="(?s)Traceback.*ValueError: a bug"):
        convert(tmp_path / "bag", tmp_path / "data", progress=False)
    assert list(tmp_path.iterdir()) == [tmp_path / "bag"]


def test_the_reading_process_ends_with_its_caller(tmp_path):
    """Killed outright (no cleanup runs), the caller takes its reading process with it: the reader's next
    send fails on the closed pipe."""
    import signal
    import subprocess
    import sys
    import time
    write_crowd(tmp_path / "bag", "sensor_msgs/msg/PointCloud2", crowd_frames(seconds=120.0))
    code = ("import sys, time; from pathlib import Path; from causal_predict_ros.bags import bagio, decode\n"
            "with bagio.open_bag(Path(sys.argv[1])) as r: track = r.connections[0]\n"
            "with decode.DecodedBag(Path(sys.argv[1]), track, []) as events:\n"
            "    next(iter(events)); print(events.child.pid, flush=True); time.sleep(60)\n")
    caller = subprocess.Popen([sys.executable, "-c", code, str(tmp_path / "bag")], stdout=subprocess.PIPE, text=True)
    reader = int(caller.stdout.readline())
    caller.send_signal(signal.SIGKILL)
    caller.wait()
    deadline = time.monotonic() + 30
    while _running(reader):
        assert time.monotonic() < deadline, "the reading process outlived its caller"
        time.sleep(0.05)


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/status") as f:
            return "zombie" not in f.read()
    except FileNotFoundError:
        return False


def test_eval_reads_only_the_ground_truth_clouds(tmp_path):
    """Another type on the ground-truth topic is not ground truth: eval (like convert) leaves it unread."""
    store = typestore()
    frames = crowd_frames()
    text = [("/crowd/causal_effects_gt", "std_msgs/msg/String", t, store.types["std_msgs/msg/String"](data="x"))
            for t, _, _ in frames[::4]]
    write_crowd(tmp_path / "bag", "sensor_msgs/msg/PointCloud2", frames, extra=text)
    result = evaluate(tmp_path / "bag", "synthetic_ranking_present", progress=False)
    assert result["scored"] > 0 and result["malformed_messages"] == 0 and result["ace"] is None
