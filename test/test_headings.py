"""Which way the rollout prior's agents head: the rules, the learned rule's network, and its training."""
import numpy as np
import pytest
import torch

from causal_predict_ros import Predictor
from causal_predict_ros.errors import DatasetError
from causal_predict_ros.model import checkpoint
from causal_predict_ros.model.autobots import Forecaster, ModelConfig
from causal_predict_ros.model.heading_net import HeadingNet, with_heading_net
from causal_predict_ros.sim import headings
from causal_predict_ros.sim.dataset import generate
from causal_predict_ros.sim.params import SimParams
from causal_predict_ros.sim.prior import prior_effects
from causal_predict_ros.train import heading as heading_training
from helpers import train_here

TINY = {"d_model": 16, "heads": 2, "ff": 32, "projection": [32, 16], "social_radius": [3.0, 1.5],
        "decoder_layers": 1, "effect_head": 32, "effect_prior": 3, "effect_prior_steps": 3}


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("headings")
    generate("open_area", 24, 4, root / "train", shard_size=12, removal="present", progress=False)
    return root


def _tracks():
    full = SimParams.max_speed * 0.4                          # metres a full-speed frame covers
    h = np.full((1, 3, 8, 2), np.nan)
    # 0: full speed along +x for five frames, then swerving slowly up and to the right
    h[0, 0, :6] = np.stack([full * np.arange(6), np.zeros(6)], -1)
    h[0, 0, 6:] = h[0, 0, 5] + np.array([[0.2, 0.2], [0.4, 0.4]])
    # 1: slow the whole time; 2: full speed along -y, observed from the third frame
    h[0, 1] = np.stack([0.2 * np.arange(8), 0.1 * np.arange(8)], -1) + 20
    h[0, 2, 2:] = np.stack([np.zeros(6), -full * np.arange(6)], -1) - 20
    return h


def test_the_full_speed_heading_aims_along_the_last_frame_walked_straight_at_full_speed():
    h = _tracks()
    disp, fast = headings.goal_heading(h), headings.goal_heading(h, "full_speed")
    aim = h[0, 0, 5] + np.array([headings.GOAL_AHEAD, 0.0])   # ahead along the last full-speed frame
    np.testing.assert_allclose(fast[0, 0], aim - h[0, 0, -1])
    np.testing.assert_allclose(disp[0, 0], h[0, 0, -1] - h[0, 0, 0])
    assert fast[0, 0, 1] / fast[0, 0, 0] < disp[0, 0, 1] / disp[0, 0, 0]   # the swerve bends it up less
    np.testing.assert_allclose(fast[0, 1], disp[0, 1])        # no full-speed frame: the displacement
    np.testing.assert_allclose(fast[0, 2] / np.linalg.norm(fast[0, 2]), [0.0, -1.0], atol=1e-9)
    with pytest.raises(ValueError, match="heading rule must be one of"):
        headings.goal_heading(h, "sideways")
    with pytest.raises(ValueError, match="needs its network's weights"):
        headings.goal_heading(h, "learned")


def test_the_learned_rule_runs_the_nets_weights_in_numpy_and_starts_as_the_displacement():
    h = _tracks()
    h[0, 1, :2] = np.nan                                      # a late start
    untrained = HeadingNet(8).arrays()
    disp = headings.goal_heading(h)
    got = headings.goal_heading(h, "learned", untrained)
    unit = disp / np.linalg.norm(disp, axis=-1, keepdims=True)
    np.testing.assert_allclose(got, unit, atol=1e-9)          # zero last layer: along the x axis
    torch.manual_seed(0)
    net = HeadingNet(8)
    for p in net.parameters():
        torch.nn.init.normal_(p, std=0.3)
    x, frames, usable = headings.features(h)
    assert x.shape == (1, 3, headings.feature_count(8)) and usable.all()
    with torch.no_grad():
        want = net.double()(torch.from_numpy(x).double()).numpy()
    np.testing.assert_allclose(headings.mlp(x.astype(np.float64), net.arrays()), want, atol=1e-9)
    turned = headings.goal_heading(h, "learned", net.arrays())
    np.testing.assert_allclose(turned, np.einsum("bna,bnak->bnk", want, frames), atol=1e-9)
    assert not np.allclose(turned, unit, atol=1e-3)
    shorter = np.concatenate([np.full_like(h[:, :, :1], np.nan), h[:, :, 1:]], axis=2)
    np.testing.assert_array_equal(headings.goal_heading(h[:, :, 1:], "learned", net.arrays()),
                                  headings.goal_heading(shorter, "learned", net.arrays()))
    with pytest.raises(ValueError, match="reads 8 frames, not 9"):
        headings.goal_heading(np.concatenate([h[:, :, :1], h], axis=2), "learned", net.arrays())
    # An agent that has not moved, or is not observed now, keeps the displacement rule (it stands still).
    h[0, 2, -1] = np.nan
    h[0, 1] = h[0, 1, -1]
    kept = headings.goal_heading(h, "learned", net.arrays())
    np.testing.assert_array_equal(kept[0, 1:], headings.goal_heading(h)[0, 1:])


def test_the_prior_rolls_out_along_the_learned_headings():
    h = np.cumsum(np.random.default_rng(2).normal(0, 0.3, (1, 6, 8, 2)), axis=2)
    torch.manual_seed(1)
    net = HeadingNet(8)
    for p in net.parameters():
        torch.nn.init.normal_(p, std=0.3)
    learned = prior_effects(h, 3, 3, heading_rule="learned", heading_weights=net.arrays())
    plain = prior_effects(h, 3, 3)
    np.testing.assert_array_equal(learned[..., 1], plain[..., 1])     # guess 1 follows the last velocity
    assert not np.allclose(learned[..., 0], plain[..., 0])
    untrained = prior_effects(h, 3, 3, heading_rule="learned", heading_weights=HeadingNet(8).arrays())
    np.testing.assert_allclose(untrained, plain, atol=1e-6)


def test_heading_samples_point_at_each_agents_goal_or_its_leader(data):
    x, y = heading_training.samples(data / "train", late_start_prob=0.0)
    from causal_predict_ros.sim import dataset
    raw = dataset.load(data / "train")
    past = raw["trajectories"][:, :, :8].astype(np.float64)
    _, frames, usable = headings.features(past)
    S = len(past)
    goal = np.where((raw["leader"] >= 0)[..., None],
                    past[np.arange(S)[:, None], np.maximum(raw["leader"], 0), -1], raw["goals"])
    world = goal - past[:, :, -1]
    keep = usable & raw["present"] & (np.linalg.norm(world, axis=-1) > heading_training.MIN_GOAL_DISTANCE)
    assert len(x) == len(y) == keep.sum() and (raw["leader"][keep] >= 0).any()
    back = np.einsum("ma,mak->mk", y.astype(np.float64), frames[keep])
    np.testing.assert_allclose(back, world[keep] / np.linalg.norm(world[keep], axis=-1, keepdims=True), atol=1e-5)
    np.savez(data / "bag.npz", present=raw["present"], trajectories=raw["trajectories"])
    with pytest.raises(DatasetError, match="no simulator goals"):
        heading_training.samples(data / "bag.npz")


def test_a_fitted_heading_net_gives_a_model_the_learned_rule_and_keeps_its_other_weights(data):
    torch.manual_seed(0)
    base = Forecaster(ModelConfig.from_dict(TINY)).eval()
    net, report = heading_training.fit([data / "train"], data / "train", epochs=15, progress=False)
    assert report["learned"]["mean"] < report["displacement"]["mean"]    # fitted on the data it is scored on
    assert report["learned"] == report["per_epoch"][report["best_epoch"] - 1]
    model = with_heading_net(base, net)
    assert model.cfg.effect_prior_heading == "learned"
    for k, v in base.state_dict().items():
        torch.testing.assert_close(model.state_dict()[k], v)
    h = np.cumsum(np.random.default_rng(4).normal(0, 0.3, (5, 8, 2)), axis=1)
    prior = Predictor(model).rollout_prior(h)
    np.testing.assert_allclose(prior, prior_effects(h[None], 3, 3, heading_rule="learned",
                                                    heading_weights=net.arrays())[0])
    with pytest.raises(ValueError, match="no rollout prior"):
        with_heading_net(Forecaster(ModelConfig.from_dict({**TINY, "effect_prior": 0, "effect_prior_steps": 10})), net)


def _train(tmp_path, data, out, init, model):
    cfg = {"method": "baseline", "train_data": str(data / "train"), "val_data": str(data / "train"), "epochs": 1,
           "batch_size": 8, "val_scenes": 8, "init": str(init), "effect_head_weight": 100.0, "lr": 1e-3,
           "model": model}
    return train_here(tmp_path, out, cfg)


def test_the_head_trains_on_the_learned_headings_prior_and_leaves_the_heading_net_as_it_was(tmp_path, data):
    torch.manual_seed(0)
    base = Forecaster(ModelConfig.from_dict(TINY)).eval()
    net = HeadingNet(8)
    for p in net.parameters():
        torch.nn.init.normal_(p, std=0.1)
    checkpoint.save(tmp_path / "learned.pt", with_heading_net(base, net))
    checkpoint.save(tmp_path / "plain.pt", base)
    learned = {**TINY, "effect_prior_heading": "learned"}
    r = _train(tmp_path, data, "run", tmp_path / "learned.pt", learned)
    assert r.returncode == 0, r.stderr[-2000:]
    after = checkpoint.load(tmp_path / "run" / "last.pt")[0]
    for k, v in net.state_dict().items():
        torch.testing.assert_close(after.heading_net.state_dict()[k], v)
    moved = after.state_dict()["effect_head.net.0.weight"] - base.state_dict()["effect_head.net.0.weight"]
    assert moved.abs().max() > 0
    for init, model in ((tmp_path / "plain.pt", learned), (tmp_path / "learned.pt", TINY)):
        r = _train(tmp_path, data, "refused", init, model)
        assert r.returncode == 2 and "heading rule" in r.stderr, r.stderr[-2000:]
