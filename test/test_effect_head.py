"""The learned effect head: one pass for every pair, the estimator switch, and training it."""
import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from causal_predict_ros import Predictor
from causal_predict_ros.constants import AMBIGUOUS, DIRECT_CAUSAL, INDIRECT_CAUSAL, NON_CAUSAL
from causal_predict_ros.errors import ConfigError, DatasetError
from causal_predict_ros.model import checkpoint
from causal_predict_ros.model.autobots import Forecaster, ModelConfig
from causal_predict_ros.model.removal import removal_effects
from causal_predict_ros.sim import scenarios
from causal_predict_ros.sim.dataset import generate
from causal_predict_ros.sim.engine import NEVER, Crowd, rollout
from causal_predict_ros.sim.params import SimParams
from causal_predict_ros.sim.visibility import seen
from causal_predict_ros.train import config as train_config
from causal_predict_ros.train import loop, losses
from causal_predict_ros.train.loop import head_pair_weights
from helpers import run_cli_here, train_here

TINY = {"d_model": 16, "heads": 2, "ff": 32, "projection": [32, 16], "social_radius": [3.0, 1.5],
        "decoder_layers": 1}


def _model(effect_head: int = 32) -> Forecaster:
    torch.manual_seed(0)
    model = Forecaster(ModelConfig.from_dict({**TINY, "effect_head": effect_head}))
    with torch.no_grad():               # untrained weights are tiny: let the agents matter
        for p in model.parameters():
            p.mul_(3.0)
    return model.eval()


def _scene(n=6, seed=0):
    rng = np.random.default_rng(seed)
    start = rng.uniform(-4, 4, (n, 1, 2))
    return start + rng.normal(0, 0.4, (n, 1, 2)) * np.arange(8)[None, :, None]


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("data")
    generate("open_area", 24, 4, root / "train", shard_size=12, removal="present", progress=False)
    generate("open_area", 8, 5, root / "val", shard_size=8, removal="present", progress=False)
    generate("open_area", 8, 6, root / "start", shard_size=8, progress=False)
    return root


def test_the_head_estimates_every_pair_in_the_forecast_pass():
    model = _model()
    p = Predictor(model)
    assert p.estimator == "head"                          # "model": the head where the model has one
    h = _scene(6)
    h[2, :5] = np.nan                                     # a late track
    h[4] = np.nan                                         # never observed
    h[5, -1] = np.nan                                     # lost at the last step: no forecast
    out = p.predict(h)
    assert out.effects.shape == (6, 6)
    assert np.isnan(np.diag(out.effects)).all() and np.isnan(out.effects[5]).all()
    assert (out.effects[[0, 1, 2, 3], 4] == 0).all()      # nothing to remove: no effect
    rest = np.isfinite(out.effects)
    assert (out.effects[rest] >= 0).all() and len(np.unique(out.effects[rest])) > 10
    # The same forecasts as a pass without effects, and the rows effect_rows gives for a batch.
    np.testing.assert_allclose(out.forecasts, p.predict(h, effects=False).forecasts, atol=1e-6, equal_nan=True)
    rows = p.effect_rows(np.stack([h, _scene(6, 1)]), 0)
    np.testing.assert_allclose(rows[0], out.effects[0], atol=1e-6, equal_nan=True)
    assert np.isnan(rows[1, 0]) and np.isfinite(rows[1, 1:]).all()


def test_the_head_sees_neighbours_beyond_the_social_radius():
    p = Predictor(_model())
    h = np.stack([np.c_[np.zeros(8), np.arange(8) * 0.5], np.c_[np.full(8, 6.0), np.arange(8) * 0.5]])
    far = p.predict(h).effects[0, 1]
    h[1, :, 0] = 7.0                                      # farther still, beyond every radius (3, 1.5)
    assert p.predict(h).effects[0, 1] != far
    removal = Predictor(p.model, estimator="removal").predict(h).effects[0, 1]
    assert removal == 0.0                                 # removing an unlinked agent changes nothing


def test_the_removal_estimator_stays_the_papers_on_a_model_with_a_head():
    model = _model()
    h = _scene(7)
    out = Predictor(model, estimator="removal").predict(h)
    hist, valid, _ = Predictor._tensors(h[None])
    with torch.no_grad():
        _, expected = removal_effects(model, hist, valid)
    expected = expected.double().numpy()
    np.fill_diagonal(expected, np.nan)
    np.testing.assert_array_equal(out.effects, expected)
    for j in (1, 4):                                       # and equal to deleting the agent's history
        rest = [k for k in range(7) if k != j]
        alone = Predictor(model).predict(h[rest], effects=False).forecasts
        gap = np.linalg.norm(out.forecasts[rest] - alone, axis=-1).mean(-1)
        np.testing.assert_allclose(out.effects[rest, j], gap, atol=1e-4)


def test_estimator_choices_and_their_errors(tmp_path):
    assert Predictor(_model(0)).estimator == "removal"
    with pytest.raises(ValueError, match="needs a model with an effect head"):
        Predictor(_model(0), estimator="head")
    with pytest.raises(ValueError, match="must be one of"):
        Predictor(_model(), estimator="oracle")
    with pytest.raises(ValueError, match="head estimator"):
        Predictor(_model(), estimator="removal").effect_rows(_scene()[None], 0)
    path = tmp_path / "m.pt"
    checkpoint.save(path, _model(0))
    assert Predictor.load(path).estimator == "removal"        # a file without the key: no head


def _train(tmp_path, data, out, **settings):
    cfg = {"method": "baseline", "train_data": str(data / "train"), "val_data": str(data / "val"), "epochs": 1,
           "batch_size": 8, "val_scenes": 8, "model": {**TINY, "effect_head": 32}, **settings}
    return train_here(tmp_path, out, cfg)


def test_training_the_head_from_a_model_without_one(tmp_path, data):
    plain = tmp_path / "plain.pt"
    checkpoint.save(plain, _model(0))
    # A learning rate too small to move anything: the forecaster's weights arrive unchanged.
    r = _train(tmp_path, data, "still", init=str(plain), lr=1e-12, effect_head_weight=100.0)
    assert r.returncode == 0, r.stderr[-2000:]
    before, after = _model(0).state_dict(), checkpoint.load(tmp_path / "still" / "last.pt")[0].state_dict()
    assert {k for k in after if k not in before} and all(k.startswith("effect_head.") for k in after
                                                         if k not in before)
    for k, v in before.items():
        torch.testing.assert_close(after[k], v, atol=1e-6, rtol=0)
    # Trained for real, the head's loss falls (three epochs, the same data).
    r = _train(tmp_path, data, "learns", init=str(plain), lr=3e-3, epochs=3, effect_head_weight=100.0,
               effect_head_log_weight=0.1, select_on="ace")
    assert r.returncode == 0, r.stderr[-2000:]
    losses = [float(row.split(",")[4]) for row in (tmp_path / "learns" / "metrics.csv").read_text().split()[1:]]
    assert losses[-1] < losses[0]
    r = run_cli_here("eval", "--model", tmp_path / "learns" / "best.pt", "--data", data / "val", "--json",
                     tmp_path / "eval.json", "--threads", "1")
    assert r.returncode == 0, r.stderr[-2000:]
    result = json.loads((tmp_path / "eval.json").read_text())
    assert result["estimator"] == "head" and result["ace"] is not None and result["auc"] is not None
    r = run_cli_here("eval", "--model", plain, "--data", data / "val", "--estimator", "head", "--json",
                     tmp_path / "no.json")
    assert r.returncode == 2 and "effect head" in r.stderr and not (tmp_path / "no.json").exists()


def test_a_head_with_a_coarse_prior_starts_from_a_model_without_one(tmp_path, data):
    plain = tmp_path / "plain.pt"
    checkpoint.save(plain, _model(0))
    model = {**TINY, "effect_head": 32, "effect_prior": 1, "effect_prior_steps": 3}
    r = _train(tmp_path, data, "coarse", init=str(plain), lr=1e-12, effect_head_weight=100.0, model=model)
    assert r.returncode == 0, r.stderr[-2000:]
    assert checkpoint.load(tmp_path / "coarse" / "last.pt")[0].cfg.effect_prior_steps == 3
    # A head trained at one resolution goes on at another: the steps are no weight.
    fine = tmp_path / "fine.pt"
    torch.manual_seed(0)
    checkpoint.save(fine, Forecaster(ModelConfig.from_dict({**model, "effect_prior_steps": 10})))
    r = _train(tmp_path, data, "on", init=str(fine), lr=1e-12, effect_head_weight=100.0, model=model)
    assert r.returncode == 0, r.stderr[-2000:]
    r = _train(tmp_path, data, "other", init=str(plain), model={**model, "ff": 48}, effect_head_weight=100.0)
    assert r.returncode == 2 and "different model config" in r.stderr


def test_a_head_can_train_on_a_prior_some_frames_old(tmp_path, data, monkeypatch):
    seen = []

    def recording(history, *args, **rule):
        seen.append(history.shape[2])
        return prior_effects(history, *args, **rule)
    from causal_predict_ros.sim import prior as prior_module  # what the loop's PriorSettings calls
    prior_effects = prior_module.prior_effects
    monkeypatch.setattr(prior_module, "prior_effects", recording)
    model = {**TINY, "effect_head": 32, "effect_prior": 1, "effect_prior_steps": 2}
    r = _train(tmp_path, data, "lagged", model=model, effect_head_weight=100.0, effect_prior_lag=2, epochs=2)
    assert r.returncode == 0, r.stderr[-2000:]
    assert set(seen) <= {6, 7, 8} and min(seen) < 8, seen       # the tracks up to 2 frames before the present
    for bad in (-1, 7, 1.5, True):                              # 7: one frame left, no velocity
        with pytest.raises(ConfigError, match="effect_prior_lag must be"):
            train_config.from_dict({"effect_prior_lag": bad})
    with pytest.raises(ConfigError, match="effect_prior_lag needs a head that reads a prior"):
        train_config.from_dict({"effect_prior_lag": 1})


def test_head_training_needs_a_head_and_present_labels(tmp_path, data):
    with pytest.raises(ConfigError, match="needs a model with an effect head"):
        train_config.from_dict({"effect_head_weight": 1.0})
    r = _train(tmp_path, data, "start", train_data=str(data / "start"), effect_head_weight=1.0)
    assert r.returncode == 2 and "present-removal labels" in r.stderr


def test_the_head_loss_weighs_causal_pairs_by_their_category():
    true = np.array([[[np.nan, 0.01, 0.05], [0.3, np.nan, 0.2], [0.0, 0.5, np.nan]]], np.float32)
    category = np.array([[[NON_CAUSAL, NON_CAUSAL, AMBIGUOUS], [DIRECT_CAUSAL, NON_CAUSAL, INDIRECT_CAUSAL],
                          [NON_CAUSAL, DIRECT_CAUSAL, NON_CAUSAL]]], np.uint8)
    estimated = torch.zeros(1, 3, 3)
    cfg = train_config.from_dict({"effect_head_ambiguous_weight": 0.5, "effect_head_direct_weight": 2.0,
                                  "effect_head_indirect_weight": 5.0, "effect_head_weight": 1.0,
                                  "model": {**TINY, "effect_head": 32}})
    weight = head_pair_weights(true, category, cfg)
    expect = np.array([[[0, 1, 0.5], [2, 0, 5], [1, 2, 0]]], np.float32)
    np.testing.assert_array_equal(weight.numpy(), expect)
    errors = np.nan_to_num(true)
    got = losses.effect_head_loss(estimated, torch.from_numpy(true), weight).item()
    assert got == pytest.approx((errors * expect).sum() / expect.sum())
    # The default weights leave the plain mean over the labelled pairs.
    plain = head_pair_weights(true, category, train_config.from_dict({}))
    got = losses.effect_head_loss(estimated, torch.from_numpy(true), plain).item()
    assert got == pytest.approx(np.nanmean(true))
    with pytest.raises(ConfigError, match="effect_head_indirect_weight"):
        train_config.from_dict({"effect_head_indirect_weight": -1})
    # Without the head's loss there is nothing to weigh.
    with pytest.raises(ConfigError, match="set effect_head_weight"):
        train_config.from_dict({"effect_head_direct_weight": 2.0})


def test_training_weighs_the_head_loss_by_the_batchs_categories(tmp_path, data, monkeypatch):
    seen = []

    def recorded(true, category, cfg):
        seen.append(category)
        return head_pair_weights(true, category, cfg)
    monkeypatch.setattr(loop, "head_pair_weights", recorded)
    settings = {"train_data": str(data / "train"), "val_data": str(data / "val"), "epochs": 1, "batch_size": 8,
                "effect_head_weight": 1.0, "model": {**TINY, "effect_head": 32}}
    loop.run(train_config.from_dict({**settings, "effect_head_indirect_weight": 3.0}), tmp_path / "a", progress=False)
    assert seen and all(c is not None and c.dtype == np.uint8 and c.shape[0] == 8 for c in seen)
    # A dataset without categories is refused with weights.
    real = loop.load_scenes

    def without_categories(path, *args, **kwargs):
        return replace(real(path, *args, **kwargs), category=None)
    monkeypatch.setattr(loop, "load_scenes", without_categories)
    with pytest.raises(DatasetError, match="categories"):
        loop.run(train_config.from_dict({**settings, "effect_head_indirect_weight": 3.0}), tmp_path / "b",
                 progress=False)
    assert not (tmp_path / "b" / "last.pt").exists()


def test_the_rollout_prior_sees_a_head_on_encounter_and_not_walkers_apart():
    from causal_predict_ros.sim.prior import prior_effects
    t = np.arange(8)[:, None] * 0.4
    towards = np.stack([np.c_[-3 + t[:, 0] * 1.0, np.zeros(8)], np.c_[3 - t[:, 0] * 1.0, np.full(8, 0.1)]])
    apart = np.stack([np.c_[-3 - t[:, 0] * 1.0, np.zeros(8)], np.c_[3 + t[:, 0] * 1.0, np.full(8, 0.1)]])
    lost = towards.copy()
    lost[1, -1] = np.nan                                  # no last observation: not in the rollout
    prior = prior_effects(np.stack([towards, apart, lost]))
    prior = prior[..., 0]
    assert prior.shape == (3, 2, 2) and prior.dtype == np.float32
    assert (prior[0][~np.eye(2, dtype=bool)] > 0.1).all()
    assert (prior[1] < 0.02).all() and (prior[2] == 0).all() and (np.diagonal(prior, axis1=1, axis2=2) == 0).all()


def test_the_rollout_prior_remembers_whom_each_agent_saw_as_the_simulator_does():
    """The rollout starts with each agent remembering the neighbours it saw in the last 1.6 s of observed
    frames, in its own coarser steps: the simulator's own memory at the present, read from 0.4 s frames."""
    from causal_predict_ros.sim.prior import last_sightings, params
    for steps in (10, 5):
        p = params(steps)
        assert p.visibility_window * p.dt == pytest.approx(SimParams().visibility_window * SimParams().dt)
    crowd = Crowd.from_arrays(*scenarios.sample_batch("open_area", 20, np.random.default_rng(4)))
    traj, _ = rollout(crowd, 8, SimParams())
    remembered = crowd.step_count - crowd.last_seen < SimParams().visibility_window
    p = params(10)
    recalled = last_sightings(traj, p) > -p.visibility_window
    both = crowd.present[:, :, None] & crowd.present[:, None, :]
    pairs = both & ~np.eye(crowd.shape[1], dtype=bool)
    in_view_now = seen(traj, p)[:, :, -1]                       # all the rollout knew at its first step before
    # The kernel looks every 0.02 s, the frames every 0.4 s: 99.4% and 95.5% on 2026-12-20.
    agree, before = (remembered == recalled)[pairs].mean(), (remembered == in_view_now)[pairs].mean()
    assert remembered[pairs].mean() > 0.5 and agree > 0.99 and agree > before + 0.02, (agree, before)
    assert (last_sightings(traj, p)[~both] == NEVER).all()


def test_a_sighting_is_dated_in_the_rollouts_steps_and_forgotten_after_1_6_s():
    """Agent 0 stands still (and so sees all round); agent 1 is near it at one observed frame only."""
    from causal_predict_ros.sim.prior import last_sightings, params
    for lag, steps, expect in ((0, 5, 0), (2, 5, -10), (3, 10, -30), (4, 5, NEVER), (6, 10, NEVER)):
        h = np.zeros((1, 2, 8, 2))
        h[0, 1] = [20.0, 0.0]                                   # far away ...
        h[0, 1, 7 - lag] = [2.0, 0.0]                           # ... but 2 m off, lag frames ago
        assert last_sightings(h, params(steps))[0, 0, 1] == expect, (lag, steps)


def test_the_prior_starts_its_rollout_from_those_sightings(monkeypatch):
    from causal_predict_ros.sim import prior
    started = []

    def recording(crowd, *args):
        started.append(crowd.last_seen.copy())
        return original(crowd, *args)
    original = prior.present_removal
    monkeypatch.setattr(prior, "present_removal", recording)
    h = np.stack([_scene(5, seed) for seed in range(3)])
    prior.prior_effects(h, 2, 5)
    want = prior.last_sightings(h, prior.params(5))
    assert (want != NEVER).any()
    np.testing.assert_array_equal(started[0], np.tile(want, (2, 1, 1)))


def test_a_head_with_the_prior_needs_it_and_the_predictor_supplies_it():
    torch.manual_seed(0)
    model = Forecaster(ModelConfig.from_dict({**TINY, "effect_head": 32, "effect_prior": 2})).eval()
    h = _scene(5)
    hist, valid, _ = Predictor._tensors(h[None])
    with pytest.raises(ValueError, match="rollout prior"):
        model(hist, valid, with_effects=True)
    out = Predictor(model).predict(h)
    assert np.isfinite(out.effects[~np.eye(5, dtype=bool)]).all()
    np.testing.assert_allclose(Predictor(model).effect_rows(h[None], 2)[0], out.effects[2], atol=1e-6)


def test_the_head_can_learn_at_its_own_rate_beside_a_forecaster_that_barely_moves(tmp_path, data):
    start = tmp_path / "start.pt"
    checkpoint.save(start, _model(32))
    # The forecaster at a learning rate too small to move anything, the head at 1e9 times it (1e-3).
    r = _train(tmp_path, data, "head_only", init=str(start), lr=1e-12, effect_head_lr_scale=1e9,
               effect_head_weight=100.0)
    assert r.returncode == 0, r.stderr[-2000:]
    before = checkpoint.load(start)[0].state_dict()
    after = checkpoint.load(tmp_path / "head_only" / "last.pt")[0].state_dict()
    moved = {k: float((after[k] - before[k]).abs().max()) for k in before}
    assert all(v < 1e-6 for k, v in moved.items() if not k.startswith("effect_head."))
    assert max(v for k, v in moved.items() if k.startswith("effect_head.")) > 1e-4
    for bad, message in [({"effect_head_lr_scale": 0}, "effect_head_lr_scale must be a positive number"),
                         ({"effect_head_lr_scale": 2.0, "model": TINY}, "effect_head_lr_scale needs a model with")]:
        with pytest.raises(ConfigError, match=message):
            train_config.from_dict({"method": "baseline", "model": {**TINY, "effect_head": 32}, **bad})


def _converging(n=6):
    angle = np.linspace(0, 2 * np.pi, n, endpoint=False) + 0.1
    inward = -np.c_[np.cos(angle), np.sin(angle)]                 # n walkers heading for one point
    return (-4 * inward[:, None] + inward[:, None] * 0.4 * np.arange(8)[None, :, None])[None]


def test_the_prior_runs_at_the_models_orca_steps_and_can_roll_out_one_guess_for_two():
    from causal_predict_ros.sim.prior import prior_effects
    h = _converging()
    fine, coarse = prior_effects(h, 2), prior_effects(h, 2, steps_per_frame=3)
    assert not np.allclose(fine, coarse) and np.corrcoef(fine.ravel(), coarse.ravel())[0, 1] > 0.8
    one = prior_effects(h, 2, steps_per_frame=3, rollouts=1)
    np.testing.assert_array_equal(one[..., 0], coarse[..., 0])
    np.testing.assert_array_equal(one[..., 1], coarse[..., 0])
    for bad in (0, 3):
        with pytest.raises(ValueError, match="rollouts must be 1 to guesses"):
            prior_effects(h, 2, rollouts=bad)
    torch.manual_seed(0)
    model = Forecaster(ModelConfig.from_dict({**TINY, "effect_head": 32, "effect_prior": 2,
                                              "effect_prior_steps": 3})).eval()
    hist, valid, _ = Predictor._tensors(h)
    with torch.inference_mode():
        expect = model(hist, valid, with_effects=True, prior=torch.from_numpy(coarse))["effects"][0].numpy()
    got = Predictor(model).predict(h[0]).effects
    off = ~np.eye(6, dtype=bool)
    np.testing.assert_allclose(got[off], expect[off], atol=1e-6)


def test_the_third_guess_averages_rollouts_with_the_first_guesses_goal_turned_either_way(monkeypatch):
    from causal_predict_ros.sim import prior
    h = _converging()
    h[0, :, 4:] += 0.3 * np.arange(4)[None, :, None] ** 2 * np.array([0.2, -0.1])    # curving: last velocity
    three, two = prior.prior_effects(h, 3, steps_per_frame=3), prior.prior_effects(h, 2, steps_per_frame=3)
    np.testing.assert_array_equal(three[..., :2], two)            # the first two guesses are unchanged
    assert not np.allclose(three[..., 2], three[..., 0]) and not np.allclose(two[..., 1], two[..., 0])
    np.testing.assert_allclose(prior._turned(np.array([[1.0, 0.0]]), 90.0), [[0.0, 1.0]], atol=1e-12)
    turns, turned = [], prior._turned
    monkeypatch.setattr(prior, "_turned", lambda d, degrees: turns.append((d, degrees)) or turned(d, degrees))
    prior.prior_effects(h, 3, steps_per_frame=3)
    assert sorted(degrees for _, degrees in turns) == [-prior.TURN_DEG, prior.TURN_DEG]
    for direction, _ in turns:                       # the observed displacement's direction is turned
        np.testing.assert_allclose(direction, h[:, :, -1] - h[:, :, 0])
    monkeypatch.setattr(prior, "TURN_DEG", 0.0)      # unturned: the mean of two first guesses, not the second
    np.testing.assert_allclose(prior.prior_effects(h, 3, steps_per_frame=3)[..., 2], two[..., 0], atol=1e-6)
    for bad in (0, 5):
        with pytest.raises(ValueError, match="guesses must be 1 to 4"):
            prior.prior_effects(h, bad)


def test_the_fourth_channel_says_who_looks_direct_in_the_observed_frames_or_the_rollout():
    from causal_predict_ros.sim import prior
    from causal_predict_ros.sim.visibility import neighbour_sets
    t = 0.4 * np.arange(8)[:, None]
    h = np.stack([np.hstack([t, 0 * t]),                      # 0 walks +x
                  np.hstack([2 + t, 0 * t]),                  # 1, two metres ahead of 0, the same way
                  np.hstack([10.8 + 2.8 - t, 0 * t]),         # 2, head-on, beyond 5 m until after the present
                  np.hstack([-30 - t, 20 + 0 * t]),           # 3, far away, walking away
                  np.full((8, 2), np.nan)])[None]             # 4, not observed
    h[0, 4, :3] = [[50, 50], [50.4, 50], [50.8, 50]]          # 4 left three frames before the present
    four = prior.prior_effects(h, 4, steps_per_frame=3)
    np.testing.assert_array_equal(four[..., :3], prior.prior_effects(h, 3, steps_per_frame=3))
    direct = four[0, ..., 3]
    assert set(np.unique(direct)) <= {0.0, 1.0} and not np.diag(direct).any()
    assert direct[0, 1] == 1                                   # seen in the observed frames
    assert not neighbour_sets(h)[0, 0, :, 2].any() and direct[0, 2] == 1     # met only in the rollout
    assert not direct[3].any() and not direct[:, 3].any()      # never near anyone
    assert not direct[4].any() and not direct[:, 4].any()      # no last observation


def test_a_head_grown_to_read_another_guess_starts_as_it_was_and_trains_on(tmp_path, data):
    from causal_predict_ros.model.effect_head import grow_prior
    two = {**TINY, "effect_head": 32, "effect_prior": 2, "effect_prior_steps": 3}
    torch.manual_seed(0)
    small = Forecaster(ModelConfig.from_dict(two)).eval()
    grown = Forecaster(ModelConfig.from_dict({**two, "effect_prior": 3})).eval()
    head = {k[len("effect_head."):]: v for k, v in small.state_dict().items() if k.startswith("effect_head.")}
    grown.load_state_dict({**small.state_dict(),
                           **{f"effect_head.{k}": v for k, v in grow_prior(head, 16, 8, 2, 3).items()}})
    h = _converging()
    hist, valid, _ = Predictor._tensors(h)
    prior = torch.rand(1, 6, 6, 3)
    with torch.inference_mode():
        before = small(hist, valid, with_effects=True, prior=prior[..., :2])["effects"]
        after = grown(hist, valid, with_effects=True, prior=prior)["effects"]
    torch.testing.assert_close(after, before)
    with pytest.raises(ValueError, match="cannot grow"):
        grow_prior(head, 16, 8, 2, 1)
    plain = tmp_path / "two.pt"
    checkpoint.save(plain, small)
    # Training grows it the same way: at a learning rate too small to move anything, the trained head
    # is the two-guess head's.
    r = _train(tmp_path, data, "still", init=str(plain), lr=1e-12, effect_head_weight=100.0,
               model={**two, "effect_prior": 3})
    assert r.returncode == 0, r.stderr[-2000:]
    still = checkpoint.load(tmp_path / "still" / "last.pt")[0].eval()
    with torch.inference_mode():
        torch.testing.assert_close(still(hist, valid, with_effects=True, prior=prior)["effects"], before)
    r = _train(tmp_path, data, "grown", init=str(plain), effect_head_weight=100.0,
               model={**two, "effect_prior": 3})
    assert r.returncode == 0, r.stderr[-2000:]
    trained = checkpoint.load(tmp_path / "grown" / "last.pt")[0]
    assert trained.cfg.effect_prior == 3
    # The new guess's weights (the log and value columns of the first layer) have left zero.
    w = trained.effect_head.net[0].weight
    base = w.shape[1] - 6
    assert w[:, base + 2].abs().sum() > 0 and w[:, base + 5].abs().sum() > 0
    r = _train(tmp_path, data, "shrunk", init=str(tmp_path / "grown" / "last.pt"), effect_head_weight=100.0,
               model=two)
    assert r.returncode == 2 and "different model config" in r.stderr


@pytest.mark.parametrize("extra", [{"effect_prior_heading": "sideways"},
                                   {"effect_prior": 0, "effect_prior_heading": "full_speed"},
                                   {"effect_prior": 0, "effect_prior_heading": "learned"}])
def test_a_prior_heading_needs_a_known_rule_and_a_prior(extra):
    with pytest.raises(ConfigError, match="effect_prior_heading"):
        ModelConfig.from_dict({**TINY, "effect_head": 32, "effect_prior": 2, **extra})


def test_the_predictor_reads_the_prior_with_the_models_heading_rule(monkeypatch):
    from causal_predict_ros.sim import prior as prior_module
    torch.manual_seed(0)
    cfg = {**TINY, "effect_head": 32, "effect_prior": 3, "effect_prior_steps": 3}
    model = Forecaster(ModelConfig.from_dict({**cfg, "effect_prior_heading": "full_speed"})).eval()
    rules = []
    real = prior_module.prior_effects
    monkeypatch.setattr(prior_module, "prior_effects",
                        lambda *a, heading_rule="displacement", heading_weights=None, **k: rules.append(
                            (heading_rule, heading_weights)) or real(*a, heading_rule=heading_rule,
                                                                     heading_weights=heading_weights, **k))
    Predictor(model).predict(_converging()[0])
    learned = Forecaster(ModelConfig.from_dict({**cfg, "effect_prior_heading": "learned"})).eval()
    Predictor(learned).predict(_converging()[0])
    assert rules[0] == ("full_speed", None) and rules[1][0] == "learned"
    for got, want in zip(rules[1][1], learned.heading_net.arrays()):
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("steps", [0, 41, 2.5, True])
def test_prior_steps_out_of_range_are_a_config_error(steps):
    with pytest.raises(ConfigError, match="effect_prior_steps"):
        ModelConfig.from_dict({**TINY, "effect_head": 32, "effect_prior": 2, "effect_prior_steps": steps})


def test_a_given_prior_is_the_one_read_and_the_staged_pass_equals_predict():
    """predict(prior=rollout_prior(h)) is predict(h); forecasts then the head on the same encoding (the
    node's order) give exactly predict's numbers; another prior changes the effects, not the forecasts."""
    torch.manual_seed(0)
    model = Forecaster(ModelConfig.from_dict({**TINY, "effect_head": 32, "effect_prior": 2})).eval()
    predictor = Predictor(model)
    h = _scene(6)
    h[4, :5] = np.nan                                        # a late start
    want = predictor.predict(h)
    prior = predictor.rollout_prior(h)
    assert prior.shape == (6, 6, 2)
    given = predictor.predict(h, prior=prior)
    np.testing.assert_array_equal(given.effects, want.effects)
    forecast, encoded = predictor.forecast_encoded(h)
    np.testing.assert_array_equal(forecast.forecasts, want.forecasts)
    np.testing.assert_array_equal(predictor.head_effects(encoded, prior), want.effects)
    other = predictor.predict(h, prior=prior * 0.0)
    np.testing.assert_array_equal(other.forecasts, want.forecasts)
    assert not np.allclose(np.nan_to_num(other.effects), np.nan_to_num(want.effects))
    for bad, message in ((prior[:5, :5], r"prior must have shape \(6, 6, 2\)"), (-prior - 1, "finite and >= 0"),
                         (np.full_like(prior, np.nan), "finite and >= 0")):
        with pytest.raises(ValueError, match=message):
            predictor.predict(h, prior=bad)
    removal = Predictor(model, estimator="removal")
    with pytest.raises(ValueError, match="read only by the head estimator"):
        removal.predict(h, prior=prior)
    with pytest.raises(ValueError, match="needs the head estimator"):
        removal.forecast_encoded(h)
    assert Predictor(_model()).rollout_prior(h) is None       # a head without a prior
