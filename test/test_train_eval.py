"""``causal-predict train`` and ``eval`` end to end on a tiny dataset and model (the command line's main() in
this process: test_bag_convert.py and test_ethucy.py run them as a user would, in processes of their own)."""
import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from causal_predict_ros.sim.dataset import generate
from helpers import run_cli_here

TINY = '{"d_model": 16, "heads": 2, "ff": 32, "projection": [32, 16]}'


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("data")
    generate("open_area", 24, 4, root / "train", shard_size=12, progress=False)
    generate("open_area", 8, 5, root / "val", shard_size=8, progress=False)
    return root


def _config(tmp_path, data, method="baseline", **extra):
    cfg = {"method": method, "train_data": str(data / "train"), "val_data": str(data / "val"), "epochs": 1,
           "batch_size": 8, "val_scenes": 8, "cf_per_scene": 3, **extra}
    path = tmp_path / f"{method}.json"
    path.write_text(json.dumps(cfg))
    return path


def _rows(run):
    with open(run / "metrics.csv") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("method", ["baseline", "augment", "contrastive", "ranking", "counterfactual"])
def test_train_each_method(tmp_path, data, method):
    run = tmp_path / "run"
    extra = {"effect_weight": 100.0} if method == "counterfactual" else {}
    r = run_cli_here("train", "--config", _config(tmp_path, data, method, **extra), "--out", run, "--set",
                     f"model={TINY}", "--quiet")
    assert r.returncode == 0, r.stderr[-2000:]
    assert (run / "best.pt").exists() and (run / "last.pt").exists()
    rows = _rows(run)
    assert len(rows) == 1 and float(rows[0]["val_ade"]) > 0
    if method == "counterfactual":                       # the effect loss, on every batch with a removal
        assert float(rows[0]["reg_loss"]) > 0


def test_frozen_projection_head_keeps_its_initial_weights(tmp_path, data):
    import torch

    from causal_predict_ros.model import checkpoint
    first, frozen = tmp_path / "first", tmp_path / "frozen"
    r = run_cli_here("train", "--config", _config(tmp_path, data), "--out", first, "--set", f"model={TINY}", "--quiet")
    assert r.returncode == 0, r.stderr[-2000:]
    r = run_cli_here("train", "--config", _config(tmp_path, data, "ranking", init=str(first / "last.pt"), lr=1e-2),
                     "--out", frozen, "--set", f"model={TINY}", "--set", "freeze_projection=true", "--quiet")
    assert r.returncode == 0, r.stderr[-2000:]
    before, after = (checkpoint.load(run / "last.pt")[0].state_dict() for run in (first, frozen))
    for name in before:
        if name.startswith("projection."):
            assert torch.equal(before[name], after[name]), name
    assert not torch.equal(before["embed.weight"], after["embed.weight"])
    r = run_cli_here("train", "--config", _config(tmp_path, data, "ranking", init=str(first / "last.pt"), epochs=2),
                     "--out", frozen, "--set", f"model={TINY}", "--resume", "--quiet")     # head no longer frozen
    assert r.returncode != 0 and "freeze_projection" in r.stderr and "Traceback" not in r.stderr


def test_counterfactual_sample_always_holds_a_causal_and_a_non_causal_neighbour():
    import numpy as np

    from causal_predict_ros.train.data import SceneSet, counterfactual_batch
    n = 6
    effects = np.zeros((1, n, n), dtype=np.float32)
    effects[0, 0] = [0.0, 0.0, 0.5, 0.01, 0.3, 0.05]     # non-causal: 1, 3; causal: 2, 4; ambiguous: 5
    present = np.ones((1, n), dtype=bool)
    scenes = SceneSet(np.zeros((1, n, 8, 2)), np.zeros((1, n, 12, 2)), present, None, effects, None)
    for seed in range(20):
        rows, agents = counterfactual_batch(scenes, np.array([0]), 2, np.random.default_rng(seed))
        assert list(rows) == [0, 0] and 0 not in agents
        assert {int(a) for a in agents} & {1, 3} and {int(a) for a in agents} & {2, 4}
    rows, agents = counterfactual_batch(scenes, np.array([0]), 0, np.random.default_rng(0))
    assert sorted(agents) == [1, 2, 3, 4, 5]                  # 0 or less: every neighbour


def test_resume_continues_and_eval_reports(tmp_path, data):
    run = tmp_path / "run"
    cfg = _config(tmp_path, data)
    assert run_cli_here("train", "--config", cfg, "--out", run, "--set", f"model={TINY}", "--quiet").returncode == 0
    r = run_cli_here("train", "--config", cfg, "--out", run, "--set", f"model={TINY}", "--set", "epochs=2",
                     "--resume", "--set", "keep_epochs=true", "--quiet")
    assert r.returncode == 0, r.stderr[-2000:]
    assert [row["epoch"] for row in _rows(run)] == ["1", "2"]
    assert (run / "epoch_2.pt").exists() and not (run / "epoch_1.pt").exists()   # kept from when asked
    (run / "metrics.csv").write_text("")              # a log whose header never reached the disk
    r = run_cli_here("train", "--config", cfg, "--out", run, "--set", f"model={TINY}", "--set", "epochs=3",
                     "--resume", "--quiet")
    assert r.returncode == 0, r.stderr[-2000:]
    assert [row["epoch"] for row in _rows(run)] == ["3"]
    out = tmp_path / "eval.json"
    r = run_cli_here("eval", "--model", run / "best.pt", "--data", data / "val", "--json", out,
                     "--plots", tmp_path / "p")
    assert r.returncode == 0, r.stderr[-2000:]
    metrics = json.loads(out.read_text())
    assert {"ade", "fde", "ace", "ace_nc", "ace_dc", "ace_ic", "auc", "spearman"} <= set(metrics)
    assert metrics["ade"] > 0 and metrics["ace"] >= 0 and 0 <= metrics["auc"] <= 1 and -1 <= metrics["spearman"] <= 1
    assert (tmp_path / "p" / "effects.png").exists() and (tmp_path / "p" / "forecasts.png").exists()


def test_a_resumed_run_ends_where_an_uninterrupted_one_does(tmp_path, data):
    # Contrastive: dropout and the loss's own generator both draw random numbers in every step.
    import torch

    from causal_predict_ros.model import checkpoint
    cfg = _config(tmp_path, data, "contrastive", epochs=2)

    def train(out, *more):
        r = run_cli_here("train", "--config", cfg, "--out", tmp_path / out, "--set", f"model={TINY}", "--quiet", *more)
        assert r.returncode == 0, r.stderr[-2000:]
        return tmp_path / out
    straight = train("straight")
    train("resumed", "--set", "epochs=1")
    resumed = train("resumed", "--resume")
    a, b = (checkpoint.load(run / "last.pt")[0].state_dict() for run in (straight, resumed))
    for name in a:
        assert torch.equal(a[name], b[name]), name
    assert _rows(straight)[1]["loss"] == _rows(resumed)[1]["loss"]
    # The command that trained it, also when main() is called in another program (here pytest).
    meta = checkpoint.read(resumed / "last.pt")["metadata"]
    assert meta["command"].startswith("causal-predict train --config") and meta["command"].endswith("--resume")


@pytest.mark.parametrize("content, message", [
    (None, "no such config"), ("method: [", "cannot parse"), ('{"methd": "baseline"}', "unknown setting"),
    ('{"method": "magic"}', "method must be"), ('{"epochs": 0}', "epochs"),
    ('{"mirror_prob": 1.5}', "mirror_prob must be between 0 and 1"),
    ('{"scale_range": 0.5}', "scale_range must be a number from 1"),
    ('{"scale_range": 1.5, "method": "ranking"}', "scale_range scales tracks, not effect labels"),
    ('{"scale_range": 1.5, "method": "augment", "sim_data": "sim"}', "scale_range scales tracks"),
    ('{"scale_range": 1.5, "method": "counterfactual"}', "scale_range scales tracks")])
def test_bad_config_one_line_error(tmp_path, content, message):
    cfg = tmp_path / "c.yaml"
    if content is not None:
        cfg.write_text(content)
    r = run_cli_here("train", "--config", cfg, "--out", tmp_path / "run")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_bad_dataset_one_line_error(tmp_path, data):
    r = run_cli_here("train", "--config", _config(tmp_path, data, train_data=str(tmp_path / "nope")),
                     "--out", tmp_path / "r")
    assert r.returncode == 2 and "does not exist" in r.stderr and "Traceback" not in r.stderr
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "shard_00000.npz").write_text("not a shard")
    r = run_cli_here("eval", "--model", "nope.pt", "--data", tmp_path / "junk")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    r = run_cli_here("train", "--config", _config(tmp_path, data, train_data=str(tmp_path / "junk")),
                     "--out", tmp_path / "r")
    assert r.returncode == 2 and "not a dataset shard" in r.stderr and "Traceback" not in r.stderr


def test_torchrun_two_ranks_train_with_ddp(tmp_path, data):
    run = tmp_path / "ddp"
    env = dict(os.environ, GLOO_SOCKET_IFNAME="lo", OMP_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
                        "-m", "causal_predict_ros", "train", "--config", str(_config(tmp_path, data, "ranking")),
                        "--out", str(run), "--set", f"model={TINY}", "--quiet"],
                       capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    assert len(_rows(run)) == 1 and (run / "best.pt").exists()


def test_auc_and_spearman_are_their_definitions():
    """The rank formulas against the definitions, with ties: AUC as the share of (causal, non-causal)
    pairs ordered right (ties half), Spearman as the correlation of mean ranks."""
    from causal_predict_ros.evaluation.metrics import average_ranks, separation
    rng = np.random.default_rng(0)
    true = rng.choice([0.0, 0.01, 0.02, 0.05, 0.1, 0.3, 1.0], 300)
    est = np.round(true * rng.uniform(0, 2, 300) + rng.normal(0, 0.05, 300), 2)    # rounded: ties
    causal, non = est[true >= 0.1], est[true <= 0.02]
    pairs = causal[:, None] - non[None]
    auc, spearman = separation(true, est)
    assert auc == pytest.approx((pairs > 0).mean() + 0.5 * (pairs == 0).mean())

    def ranks(x):                                   # n^2: values below, plus half the ties, plus one half
        return (x[None] < x[:, None]).sum(1) + 0.5 * (x[None] == x[:, None]).sum(1) + 0.5
    np.testing.assert_allclose(average_ranks(est), ranks(est))
    assert spearman == pytest.approx(np.corrcoef(ranks(true), ranks(est))[0, 1])
    assert separation(true, true)[0] == 1.0 and separation(true, -true)[0] == 0.0
    assert separation(np.full(5, 0.5), np.arange(5.0)) == (None, None)          # nothing to compare


def test_the_scorecard_against_the_zero_estimator():
    """ACE by category, and the causal categories' ACE over the zero estimator's (its error is the true
    effect) on the same pairs; None for a category without pairs."""
    from causal_predict_ros.constants import DIRECT_CAUSAL, INDIRECT_CAUSAL, NON_CAUSAL
    from causal_predict_ros.evaluation.metrics import against_zero
    true = np.array([0.0, 0.01, 0.4, 0.6, 0.2])
    est = np.array([0.02, 0.0, 0.3, 0.9, 0.05])
    cat = np.array([NON_CAUSAL, NON_CAUSAL, DIRECT_CAUSAL, DIRECT_CAUSAL, INDIRECT_CAUSAL])
    got = against_zero(true, est, cat)
    assert got["ace_nc"] == pytest.approx(0.015) and got["ace_dc"] == pytest.approx(0.2)
    assert got["dc_vs_zero"] == pytest.approx(0.2 / 0.5) and got["ic_vs_zero"] == pytest.approx(0.15 / 0.2)
    assert against_zero(true, true, cat)["dc_vs_zero"] == 0.0
    none = against_zero(true[:4], est[:4], cat[:4])
    assert none["ace_ic"] is None and none["ic_vs_zero"] is None and none["auc"] is not None


@pytest.mark.parametrize("method", ["ranking", "contrastive"])
def test_compare_without_dropout_leaves_the_removal_alone_in_the_comparison(data, method):
    """The regulariser of one batch under two dropout draws: the same with compare_without_dropout (the
    embeddings it compares differ by the removal only), different without (independent masks)."""
    import torch

    from causal_predict_ros.model.autobots import Forecaster, ModelConfig
    from causal_predict_ros.sim.scene_set import load_scenes
    from causal_predict_ros.train.config import TrainConfig
    from causal_predict_ros.train.loop import TrainingObjective
    scenes = load_scenes(data / "train")
    idx = np.arange(8)
    model = Forecaster(ModelConfig(d_model=16, heads=2, ff=32, projection=(32, 16)))
    model.train()

    def regulariser(without_dropout: bool, draw: int) -> float:
        cfg = TrainConfig(method=method, cf_per_scene=3, compare_without_dropout=without_dropout,
                          pair_min_gap=0.0, margin=1.0)          # every pair hinged: a loss that is not 0
        torch.manual_seed(draw)
        _, _, reg, _, _ = TrainingObjective(model, cfg)(scenes, idx, np.random.default_rng(0),
                                                     torch.Generator().manual_seed(0))
        return float(reg.detach())

    assert regulariser(True, 1) == regulariser(True, 2) != 0.0
    assert regulariser(False, 1) != regulariser(False, 2)
    assert model.training                                          # left in training mode


def test_others_only_keeps_the_egos_past_and_changes_only_the_others(data):
    """Counterfactual scenes that differ from the factual one only in the ego's past: the removal
    estimate sees an effect, the others-only estimate none."""
    import torch

    from causal_predict_ros import Predictor
    from causal_predict_ros.evaluation.metrics import evaluate, removal_estimates, scene_forecasts
    from causal_predict_ros.model.autobots import Forecaster, ModelConfig
    from causal_predict_ros.sim.scene_set import SceneSet, load_scenes
    torch.manual_seed(0)
    predictor = Predictor(Forecaster(ModelConfig(d_model=16, heads=2, ff=32, projection=(32, 16))))
    scenes = load_scenes(data / "val")
    traj = np.concatenate([scenes.past, scenes.future], 2)
    cf = np.repeat(traj[:, None], traj.shape[1], 1)                  # [s, j]: the factual scene ...
    cf[:, :, 0, :8] += np.linspace(0, 0.5, 8)[:, None]               # ... with the ego's past bent
    bent = SceneSet(scenes.past, scenes.future, scenes.present, cf, scenes.effects, scenes.category, "start")
    idx = np.arange(len(bent))
    factual, _ = scene_forecasts(predictor, bent, idx, False)
    s, a = np.nonzero(bent.present)
    keep = a != 0
    plain = removal_estimates(predictor, bent, s[keep], a[keep], factual[s[keep]])
    others = removal_estimates(predictor, bent, s[keep], a[keep], factual[s[keep]], keep_ego_past=True)
    assert plain.min() > 1e-3 and np.abs(others).max() < 1e-5
    assert set(evaluate(predictor, bent)["others_only"]) == {"ace_dc", "ace_ic", "slope_direct", "slope_indirect"}
    assert "others_only" not in evaluate(predictor, bent, others_only=False)


def _transform_setup(data):
    """For the per-scene transform tests: the training set, a batch of it, that batch's random stream
    past its late-start draws (whether, how late: what every batch draws first), and the loss of one
    batch of given scenes under a config, with a small model and torch's draws seeded alike."""
    import torch

    from causal_predict_ros.constants import OBS_FRAMES
    from causal_predict_ros.model.autobots import Forecaster, ModelConfig
    from causal_predict_ros.sim.scene_set import load_scenes
    from causal_predict_ros.train.loop import TrainingObjective
    scenes = load_scenes(data / "train")
    idx = np.array([9, 2, 17, 5, 11, 0, 20, 14])
    rng = np.random.default_rng(0)
    rng.random((len(idx), scenes.present.shape[1]))
    rng.integers(1, OBS_FRAMES, size=(len(idx), scenes.present.shape[1]))
    model = Forecaster(ModelConfig(d_model=16, heads=2, ff=32, projection=(32, 16)))

    def loss(s, cfg) -> float:
        torch.manual_seed(0)
        return float(TrainingObjective(model, cfg)(s, idx, np.random.default_rng(0),
                                                   torch.Generator().manual_seed(0))[0].detach())
    return scenes, idx, rng, loss


@pytest.mark.parametrize("method", ["ranking", "augment"])
def test_mirror_prob_trains_on_the_mirrored_scenes(data, method):
    """mirror_prob 0.5: exactly the loss of the scenes it draws, mirrored (y -> -y, counterfactuals too)
    beforehand (a mirror_prob too small to flip any keeps the random stream the same); and not the loss of
    the scenes themselves, which the model does not see as the same."""
    import dataclasses

    from causal_predict_ros.train.config import TrainConfig
    scenes, idx, rng, batch_loss = _transform_setup(data)
    drawn = idx[rng.random(len(idx)) < 0.5]         # after the late starts: the scenes to mirror
    assert 0 < len(drawn) < len(idx)
    sign = np.ones((len(scenes), 1, 1, 2), np.float32)
    sign[drawn, ..., 1] = -1.0
    mirrored = dataclasses.replace(scenes, past=scenes.past * sign, future=scenes.future * sign,
                                   cf=np.asarray(scenes.cf) * sign[:, None])

    def loss(s, prob: float) -> float:
        return batch_loss(s, TrainConfig(method=method, cf_per_scene=3, mirror_prob=prob, pair_min_gap=0.0,
                                         margin=1.0))

    assert loss(scenes, 0.5) == loss(mirrored, 1e-12)
    assert loss(scenes, 0.5) != loss(scenes, 1e-12)


def test_scale_range_trains_on_the_scaled_scenes(data):
    """scale_range 1.5: the loss of the batch's scenes each scaled beforehand by the factor it draws, from
    1/1.5 to 1.5 (after the late-start draws, in the order of the batch's rows); not the loss of the scenes
    themselves."""
    import dataclasses

    from causal_predict_ros.train.config import TrainConfig, from_dict
    scenes, idx, rng, batch_loss = _transform_setup(data)
    factor = np.ones((len(scenes), 1, 1, 1), np.float32)
    factor[idx, 0, 0, 0] = np.exp(rng.uniform(-1.0, 1.0, len(idx)) * np.log(1.5))
    assert factor[idx].min() < 0.9 and factor[idx].max() > 1.1
    scaled = dataclasses.replace(scenes, past=scenes.past * factor, future=scenes.future * factor)

    def loss(s, scale_range: float) -> float:
        return batch_loss(s, TrainConfig(scale_range=scale_range))

    # (baseline draws nothing after the scale; the factors and products are the same float32 arithmetic)
    assert loss(scenes, 1.5) == loss(scaled, 1.0)
    assert loss(scenes, 1.5) != pytest.approx(loss(scenes, 1.0), rel=1e-3)
    # Accepted where nothing reads the scaled scenes' labels: the regulariser's simulated scenes are not scaled.
    assert from_dict({"scale_range": 1.5, "method": "ranking", "sim_data": "sim"}).scale_range == 1.5
