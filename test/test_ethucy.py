"""ETH-UCY as training data: windows read from the text files equal those of `bag from-ethucy` + `bag
convert`, the benchmark's protocol (constant velocity reproduces its README's table), fractions, the
fold datasets, sim-to-real training and the experiment runner."""
import json
from pathlib import Path

import numpy as np
import pytest

from causal_predict_ros.bags.convert import convert
from causal_predict_ros.ethucy import experiments, folds
from causal_predict_ros.ethucy import windows as win
from causal_predict_ros.ethucy.files import read_scene
from causal_predict_ros.sim.dataset import generate, scenes_of_windows
from causal_predict_ros.sim.scene_set import load_scenes
from helpers import run_cli_here

ROOT = Path(__file__).resolve().parents[1]
ETHUCY = ROOT.parent / "shared" / "data" / "ethucy"
needs_ethucy = pytest.mark.skipif(not (ETHUCY / "README.md").is_file(),
                                  reason=f"ETH-UCY is not at {ETHUCY} (only the project's workspace has it)")
TINY = '{"d_model": 16, "heads": 2, "ff": 32, "projection": [32, 16]}'

# The benchmark README's table (test windows, agents in them, constant / zero velocity ADE and FDE).
README_TABLE = {"eth": (70, 181, 0.99, 2.23, 2.84, 4.82), "hotel": (301, 1053, 0.32, 0.62, 1.15, 2.09),
                "univ": (947, 24334, 0.52, 1.17, 1.36, 2.47), "zara1": (602, 2253, 0.43, 0.96, 2.51, 4.61),
                "zara2": (921, 5833, 0.33, 0.73, 1.38, 2.53)}
README_AVERAGE = (0.52, 1.14, 1.85, 3.31)


def walkers(frames, ids, start=0, jump_after=None, jump=0):
    """Rows (frame id, pedestrian, x, y) of pedestrians walking straight, each its own speed; frame ids
    step by 10, with a jump of ``jump`` ids after frame index ``jump_after``."""
    rows = []
    for k in range(frames):
        f = start + 10 * k + (jump if jump_after is not None and k > jump_after else 0)
        for p, (first, last) in ids.items():
            if first <= k <= last:
                rows.append((f, p, 0.3 * p + 0.4 * k * (1 + 0.1 * p), 1.5 * p - 0.05 * k))
    return rows


def write_rows(path, rows):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(f"{f}\t{p}\t{x!r}\t{y!r}\n" for f, p, x, y in rows))
    return path


# Two segments (a jump of 600 frame ids after frame 29); pedestrian 3 leaves early, 4 enters late.
SCENE = walkers(55, {1: (0, 29), 2: (0, 29), 3: (0, 12), 4: (20, 54), 5: (30, 54), 6: (30, 54)},
                jump_after=29, jump=600)


def stored_windows(dataset):
    """The windows a dataset folder stores, each as the arrays of its own agents."""
    out = []
    for shard in sorted(Path(dataset).glob("shard_*.npz")):
        with np.load(shard) as z:
            for r in range(len(z["stamp"])):
                n = int((z["ids"][r] >= 0).sum())
                out.append({k: z[k][r] if k == "stamp" else z[k][r][:n]
                            for k in ("trajectories", "present", "complete", "ids", "stamp")})
    return out


def assert_same_windows(direct, converted):
    assert [round(float(w["stamp"]), 6) for w in direct] == [round(float(w["stamp"]), 6) for w in converted]
    for a, b in zip(direct, converted):
        for key in ("ids", "present", "complete"):
            np.testing.assert_array_equal(a[key], b[key])
        np.testing.assert_allclose(a["trajectories"], b["trajectories"], atol=1e-5)    # NaN in the same places


def windows_through_a_bag(tmp_path, text_file):
    bag, data = tmp_path / "bag", tmp_path / "data"
    r = run_cli_here("bag", "from-ethucy", text_file, "--out", bag)
    assert r.returncode == 0, r.stderr
    convert(bag, data, progress=False)
    return stored_windows(data)


# -- windows ----------------------------------------------------------------------------------------------

def test_windows_stay_inside_segments_and_keep_partial_neighbours(tmp_path):
    windows = win.scene_windows(read_scene(write_rows(tmp_path / "s.txt", SCENE)))
    # Segment 1: frames 0-29, 11 windows; segment 2: frames 30-54, 6 windows; none across the jump.
    assert len(windows) == 11 + 6
    assert windows[0]["ids"].tolist() == [1, 2, 3]
    second = windows[1]                                              # frames 1-20
    assert second["ids"].tolist() == [1, 2, 3, 4] and second["complete"].tolist() == [True, True, False, False]
    assert second["present"].tolist() == [True, True, True, False]   # 4 enters in the future part only
    assert np.isnan(second["trajectories"][2, 12:]).all() and np.isfinite(second["trajectories"][2, :12]).all()
    np.testing.assert_allclose(second["stamp"], 8 * 0.4)
    assert [w["ids"].tolist() for w in windows[11:]] == [[4, 5, 6]] * 6
    assert len(win.protocol(windows)) == len(windows)               # each has two complete walkers
    lonely = write_rows(tmp_path / "one.txt", walkers(25, {1: (0, 24), 2: (0, 10)}))
    assert win.scene_windows(read_scene(lonely)) and not win.protocol(win.scene_windows(read_scene(lonely)))


def test_direct_windows_equal_bag_from_ethucy_then_convert(tmp_path):
    src = write_rows(tmp_path / "s.txt", SCENE)
    direct = win.scene_windows(read_scene(src), stamp_offset=1000.0)      # the bag's stamps: time + 1000 s
    assert_same_windows(direct, windows_through_a_bag(tmp_path, src))


@needs_ethucy
@pytest.mark.parametrize("text", ["zara1/test/crowds_zara01.txt", "eth/test/biwi_eth.txt"])
def test_real_scene_gives_the_same_windows_both_ways(tmp_path, text):
    src = ETHUCY / text
    direct = win.scene_windows(read_scene(src), stamp_offset=1000.0)
    assert len(direct) > 200
    assert_same_windows(direct, windows_through_a_bag(tmp_path, src))


@needs_ethucy
def test_constant_velocity_reproduces_the_benchmark_table():
    table = folds.baseline_table(ETHUCY)
    for fold, (n_windows, agents, *errors) in README_TABLE.items():
        row = table[fold]
        assert (row["windows"], row["agents"]) == (n_windows, agents)
        ours = [row[k] for k in ("cv_ade", "cv_fde", "zero_ade", "zero_fde")]
        # The README prints three-decimal values at two (eth's 0.9954 is 0.995 there, printed 0.99).
        assert [round(round(v, 3), 2) for v in ours] == list(errors), fold
    average = [table["average"][k] for k in ("cv_ade", "cv_fde", "zero_ade", "zero_fde")]
    assert [round(round(v, 3), 2) for v in average] == list(README_AVERAGE)


# -- fractions and fold datasets ------------------------------------------------------------------------

def test_fractions_are_whole_nested_blocks():
    full = folds.fraction_blocks(400, 1.0, "a.txt")
    quarter, half = (folds.fraction_blocks(400, f, "a.txt") for f in (0.25, 0.5))
    assert full.all() and quarter.sum() == 100 and half.sum() == 200
    assert (quarter <= half).all()                                   # 25% of the data lies inside 50%
    assert np.array_equal(quarter, folds.fraction_blocks(400, 0.25, "a.txt"))      # the same every time
    starts = np.flatnonzero(np.diff(np.r_[0, quarter.astype(int)]) == 1)
    assert len(starts) <= 2                                          # two blocks of 50 consecutive windows


# In fake_benchmark's 21 windows of 40 frames, walkers 1 and 2 are complete in all, 3 in 16, 4 in 12.
SCORED = 2 * 21 + 16 + 12


def fake_benchmark(root):
    """Five folds of small files: each scene's walkers, in the benchmark's layout."""
    for k, fold in enumerate(folds.FOLDS):
        for split, offset in (("train", 0), ("val", 1), ("test", 2)):
            rows = walkers(40, {1: (0, 39), 2: (0, 39), 3: (5, 39), 4: (0, 30)}, start=100 * (k + offset))
            write_rows(root / fold / split / f"{fold}_{split}.txt", rows)
    return root


def test_prepare_writes_loadable_folds_and_resumes(tmp_path):
    root = fake_benchmark(tmp_path / "ethucy")
    r = run_cli_here("ethucy", "prepare", "--root", root, "--out", tmp_path / "data", "--fractions", "1", "0.5")
    assert r.returncode == 0, r.stderr
    for fold in folds.FOLDS:
        for split in ("train", "train_50", "val", "test"):
            assert (tmp_path / "data" / fold / split / "stats.json").exists()
    scenes = load_scenes(tmp_path / "data" / "eth" / "test")
    assert len(scenes) == SCORED and scenes.cf is None and scenes.effects is None
    stamp = (tmp_path / "data" / "eth" / "test" / "stats.json").stat().st_mtime_ns
    r = run_cli_here("ethucy", "prepare", "--root", root, "--out", tmp_path / "data")
    assert r.returncode == 0 and (tmp_path / "data" / "eth" / "test" / "stats.json").stat().st_mtime_ns == stamp


def test_prepare_without_the_benchmark_is_a_one_line_error(tmp_path):
    r = run_cli_here("ethucy", "prepare", "--root", tmp_path / "nowhere", "--out", tmp_path / "data")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "no ETH-UCY files" in r.stderr
    assert not (tmp_path / "data").exists() or not any((tmp_path / "data").rglob("*.npz"))


def test_big_crowds_become_scenes_of_an_agent_and_its_nearest():
    rng = np.random.default_rng(0)
    n = 30
    traj = np.cumsum(rng.normal(size=(1, n, 20, 2)), 2).astype(np.float32)
    traj[0, 25:, 10:] = np.nan                                     # 5 incomplete agents
    windows = {"trajectories": traj, "present": np.ones((1, n), bool),
               "complete": np.isfinite(traj[..., 0]).all(-1), "ids": np.arange(n)[None], "stamp": np.zeros(1)}
    scenes = scenes_of_windows(windows, one_per_window=True, max_agents=8)
    ids = scenes["ids"]
    assert ids.shape[1] == 8 and len(ids) >= 25 // 8 + 1
    covered = set(ids[ids >= 0].tolist())
    assert set(range(25)) <= covered                               # every complete agent is in a scene
    assert all(windows["complete"][0, s[0]] for s in ids)           # each scene's ego is a complete agent
    for s, row in zip(scenes["trajectories"], ids):                  # and its neighbours are its nearest
        last = traj[0, :, 7]
        d = np.linalg.norm(last - last[row[0]], axis=-1)
        assert d[row[row >= 0]].max() <= np.sort(d)[7] + 1e-6
        np.testing.assert_array_equal(s[row >= 0], traj[0, row[row >= 0]])
    whole = scenes_of_windows(windows, one_per_window=True)
    assert len(whole["ids"]) == 1 and whole["ids"][0, 0] == 0


def test_every_agent_scored_from_one_pass_equals_a_pass_per_ego(tmp_path):
    from causal_predict_ros.evaluation.metrics import all_agent_scores, evaluate
    from causal_predict_ros.model.autobots import Forecaster, ModelConfig
    from causal_predict_ros.model.predictor import Predictor
    root = fake_benchmark(tmp_path / "ethucy")
    folds.prepare(root, tmp_path / "data", folds=("eth",))
    predictor = Predictor(Forecaster(ModelConfig(d_model=16, heads=2, ff=32, projection=(32, 16))).eval())
    test = tmp_path / "data" / "eth" / "test"
    per_ego = evaluate(predictor, load_scenes(test), others_only=False)
    once = all_agent_scores(predictor, load_scenes(test, one_per_window=True))
    assert once["agents"] == per_ego["scored"] == SCORED
    assert once["ade"] == pytest.approx(per_ego["ade"], rel=1e-6)
    assert once["fde"] == pytest.approx(per_ego["fde"], rel=1e-6)


# -- sim-to-real training and the runner -------------------------------------------------------------------

@pytest.fixture(scope="module")
def benchmark(tmp_path_factory):
    root = tmp_path_factory.mktemp("bench")
    fake_benchmark(root / "ethucy")
    for fraction in (1.0, 0.5):
        folds.prepare(root / "ethucy", root / "data", fraction, folds=("zara1",))
    generate("open_area", 16, 3, root / "sim", shard_size=16, progress=False)
    return root


def _sim_to_real_config(tmp_path, benchmark, method, **extra):
    cfg = {"method": method, "train_data": str(benchmark / "data" / "zara1" / "train"),
           "val_data": str(benchmark / "data" / "zara1" / "val"), "epochs": 2, "batch_size": 4,
           "one_scene_per_window": True, "size_buckets": True, "max_scene_agents": 3, "sim_batch_size": 4,
           "cf_per_scene": 3, "lr_schedule": "cosine", "compare_without_dropout": True, **extra}
    if method != "baseline":
        cfg["sim_data"] = str(benchmark / "sim")
    path = tmp_path / f"{method}.json"
    path.write_text(json.dumps(cfg))
    return path


@pytest.mark.parametrize("method", ["baseline", "vanilla", "augment", "contrastive", "ranking"])
def test_sim_to_real_trains_each_method(tmp_path, benchmark, method):
    import csv
    run = tmp_path / "run"
    r = run_cli_here("train", "--config", _sim_to_real_config(tmp_path, benchmark, method), "--out", run,
                     "--set", f"model={TINY}", "--quiet")
    assert r.returncode == 0, r.stderr[-2000:]
    rows = list(csv.DictReader(open(run / "metrics.csv")))
    assert len(rows) == 2 and all(float(row["val_ade"]) > 0 for row in rows)
    assert float(rows[1]["lr"]) < float(rows[0]["lr"])                  # the cosine schedule falls
    reg = [float(row["reg_loss"]) for row in rows]
    assert (max(reg) > 0) == (method != "baseline")                   # the simulated batch's part


@pytest.mark.parametrize("settings, message", [
    ({"method": "vanilla", "sim_data": None}, "needs sim_data"),
    ({"method": "baseline", "sim_data": "x"}, "leave sim_data out"),
    ({"method": "counterfactual", "sim_data": "x"}, "with sim_data the method must be"),
    ({"max_scene_agents": 1}, "max_scene_agents"),
    ({"lr_schedule": "step"}, "lr_schedule"),
    ({"select_on": "ace"}, "select_on must be ade"),
])
def test_bad_sim_to_real_settings_are_config_errors(settings, message):
    from causal_predict_ros.errors import ConfigError
    from causal_predict_ros.train.config import from_dict
    base = {"one_scene_per_window": True}
    with pytest.raises(ConfigError, match=message):
        from_dict({**base, **settings})


def test_runner_writes_results_skips_finished_runs_and_tabulates(tmp_path, benchmark):
    config = _sim_to_real_config(tmp_path, benchmark, "baseline", epochs=1)
    args = ["ethucy", "experiments", "--data", benchmark / "data", "--sim-data", benchmark / "sim", "--out",
            tmp_path / "runs", "--config", config, "--folds", "zara1", "--methods", "baseline", "ranking",
            "--fractions", "1", "0.5", "--set", f"model={TINY}", "--quiet"]
    r = run_cli_here(*args)
    assert r.returncode == 0, r.stderr[-2000:]
    results = sorted((tmp_path / "runs").glob("zara1/*/result.json"))
    assert [p.parent.name for p in results] == ["baseline_100_s0", "baseline_50_s0", "ranking_100_s0",
                                                "ranking_50_s0"]
    first = json.loads(results[0].read_text())
    assert first["test_agents"] == SCORED and first["val_ade"] > 0 and first["config"]["sim_data"] is None
    assert json.loads(results[2].read_text())["config"]["sim_data"] == str(benchmark / "sim")
    stamps = [p.stat().st_mtime_ns for p in results]
    r = run_cli_here(*args)                                                   # everything done: nothing reruns
    assert r.returncode == 0 and [p.stat().st_mtime_ns for p in results] == stamps
    summary = experiments.summarise(tmp_path / "runs")
    assert summary["1.0"]["ranking"]["zara1"]["ade"] == pytest.approx(json.loads(results[2].read_text())["test_ade"])
    assert "average" not in summary["1.0"]["ranking"]                  # four folds have no run
    table = experiments.markdown(summary, None)
    assert "+ Ranking (sim-to-real), 1 seed" in table and "paper: + Ranking" in table and "50% of the real" in table


def test_a_simulated_batch_without_counterfactuals_adds_exactly_zero():
    import torch

    from causal_predict_ros.model.autobots import Forecaster, ModelConfig
    from causal_predict_ros.sim.scene_set import SceneSet
    from causal_predict_ros.train.config import from_dict
    from causal_predict_ros.train.loop import _regulariser
    cfg = from_dict({"method": "ranking", "sim_data": "x", "compare_without_dropout": True})
    model = Forecaster(ModelConfig(d_model=16, heads=2, ff=32, projection=(32, 16)))
    past = np.full((2, 3, 8, 2), np.nan, np.float32)
    past[:, 0] = np.arange(8)[:, None] * 0.4                          # the ego alone: nobody to remove
    lonely = SceneSet(past, np.zeros((2, 3, 12, 2), np.float32), np.array([[True, False, False]] * 2),
                      np.zeros((2, 3, 3, 20, 2), np.float32), np.zeros((2, 3, 3), np.float32), None, "start")
    hidden = np.zeros((2, 3, 8), bool)
    factual = (torch.from_numpy(np.nan_to_num(past)), torch.from_numpy(np.isfinite(past).all(-1)))
    loss = _regulariser(model, cfg, lonely, np.arange(2), None, hidden, np.random.default_rng(0), None, factual)
    assert float(loss.detach()) == 0.0 and loss.requires_grad
