"""The forecaster: counterfactuals by masking are exact, the Predictor API, safe checkpoint loading."""

import sys

import numpy as np
import pytest
import torch

from causal_predict_ros import Predictor
from causal_predict_ros.model import allocator, checkpoint
from causal_predict_ros.model.autobots import Forecaster, ModelConfig
from causal_predict_ros.model.checkpoint import ModelLoadError
from causal_predict_ros.model.removal import removal_effects


def _scene(n, seed=0):
    rng = np.random.default_rng(seed)
    start = rng.uniform(-4, 4, (n, 1, 2))
    vel = rng.normal(0, 0.4, (n, 1, 2))
    return start + vel * np.arange(8)[None, :, None]


RADII = {"all_pairs": None, "radius": (3.0, 1.5)}
# The exactness tests also run the shipped models' architecture (one decoder layer).
NETWORKS = {"all_pairs": {}, "radius": {"social_radius": (3.0, 1.5)},
            "radius_one_decoder_layer": {"social_radius": (3.0, 1.5), "decoder_layers": 1},
            "velocity_residual": {"social_radius": (3.0, 1.5), "velocity_residual": True}}


@pytest.fixture(scope="module", params=list(RADII))
def model_file(request, tmp_path_factory):
    torch.manual_seed(0)
    model = Forecaster(ModelConfig(social_radius=RADII[request.param]))
    # Untrained weights are tiny; scale them up so that agents really interact in these tests.
    with torch.no_grad():
        for p in model.parameters():
            p.mul_(3.0)
    path = tmp_path_factory.mktemp("m") / "model.pt"
    checkpoint.save(path, model, {"note": "test"})
    return path


@pytest.fixture(scope="module")
def predictor(model_file):
    return Predictor.load(model_file)


def test_masking_equals_deleting(predictor):
    h = _scene(7)
    h[2, :3] = np.nan                     # a partial history
    h[5, :] = np.nan                      # an agent with no observation at all
    h[5, 6:] = [[1.0, 1.0], [1.2, 1.1]]
    out = predictor.predict(h)
    for j in range(7):
        rest = [k for k in range(7) if k != j]
        alone = predictor.predict(h[rest], effects=False).forecasts
        full = predictor.predict(h).forecasts
        gap = np.linalg.norm(full[rest] - alone, axis=-1).mean(-1)
        # effects[:, j] is exactly the displacement that deleting j causes
        assert np.allclose(out.effects[rest, j], gap, atol=1e-4)
    assert np.nanmax(out.effects) > 1e-3, "agents should influence each other"


@pytest.mark.parametrize("network", list(NETWORKS.values()), ids=list(NETWORKS))
def test_network_masking_equals_deleting_to_1e4_m(network):
    torch.manual_seed(1)
    model = Forecaster(ModelConfig(**network)).eval()
    hist = torch.cumsum(torch.randn(2, 6, 8, 2) * 0.3, 2)
    valid = torch.ones(2, 6, 8, dtype=torch.bool)
    valid[1, 3, :4] = False
    keep = torch.ones(2, 7, 6, dtype=torch.bool)
    keep[:, torch.arange(1, 7), torch.arange(6)] = False
    with torch.no_grad():
        masked = model(hist, valid, keep)["mu"]
        for j in range(6):
            rest = [k for k in range(6) if k != j]
            deleted = model(hist[:, rest], valid[:, rest])["mu"][:, 0]
            assert (masked[:, j + 1, rest] - deleted).abs().max() < 1e-4


@pytest.mark.parametrize("network", list(NETWORKS.values()), ids=list(NETWORKS))
def test_sparse_removal_effects_equal_the_masked_batch(network):
    torch.manual_seed(2)
    # In float64, so that the comparison tests the bookkeeping rather than float32 round-off.
    model = Forecaster(ModelConfig(**network)).double().eval()
    with torch.no_grad():
        for p in model.parameters():
            p.mul_(3.0)
    n = 9
    hist = torch.from_numpy(_scene(n, seed=3))[None]
    valid = torch.ones(1, n, 8, dtype=torch.bool)
    valid[0, 4, :5] = False
    keep = torch.ones(1, n + 1, n, dtype=torch.bool)
    keep[0, torch.arange(1, n + 1), torch.arange(n)] = False
    with torch.no_grad():
        mu = model(hist, valid, keep)["mu"][0]
        runs = [removal_effects(model, hist, valid, merge, dense=False) for merge in (None, True, False)]
        runs += [removal_effects(model, hist, valid, dense=True), removal_effects(model, hist, valid)]
    dense = (mu[1:] - mu[0]).norm(dim=-1).mean(-1).T          # [i, j]
    off = ~torch.eye(n, dtype=torch.bool)
    for fast_mu, effects in runs:     # sparse (social calls chosen, merged, separate), dense, chosen
        assert (fast_mu - mu[0]).abs().max() < 1e-9
        assert (effects - dense)[off].abs().max() < 1e-9
    if "social_radius" in network:
        # Agents beyond the chain of radii are not recomputed: their effect is exactly zero.
        assert (effects[off] == 0).any() and (effects[off] > 1e-3).any()


def test_social_radius_needs_one_value_per_layer():
    with pytest.raises(ValueError, match="one radius per encoder layer"):
        Forecaster(ModelConfig(social_radius=(3.0,)))


def test_forecasts_follow_rigid_motions_of_the_scene(predictor):
    h = _scene(5, seed=3)
    a = np.deg2rad(37)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    moved = h @ rot.T + [100.0, -50.0]
    base, other = predictor.predict(h), predictor.predict(moved)
    assert np.allclose(base.forecasts @ rot.T + [100.0, -50.0], other.forecasts, atol=2e-3)
    assert np.allclose(base.effects, other.effects, atol=2e-3, equal_nan=True)


def test_predict_api_shapes_and_nan_handling(predictor):
    h = _scene(4)
    h[3, -1] = np.nan                          # no last observation: no forecast
    before = h.copy()
    out = predictor.predict(h)
    assert np.array_equal(h, before, equal_nan=True), "input mutated"
    assert out.forecasts.shape == (4, 12, 2) and out.effects.shape == (4, 4)
    assert np.isfinite(out.forecasts[:3]).all() and np.isnan(out.forecasts[3]).all()
    assert np.isnan(np.diag(out.effects)).all()
    assert np.isnan(out.effects[3]).all() and np.isfinite(out.effects[:3, 3]).all()
    assert predictor.predict(h, effects=False).effects is None


def test_one_and_zero_agents(predictor):
    one = predictor.predict(_scene(1))
    assert one.forecasts.shape == (1, 12, 2) and np.isfinite(one.forecasts).all()
    assert one.effects.shape == (1, 1) and np.isnan(one.effects[0, 0])
    none = predictor.predict(np.zeros((0, 8, 2)))
    assert none.forecasts.shape == (0, 12, 2) and none.effects.shape == (0, 0)


@pytest.mark.parametrize("bad, message", [(np.zeros((3, 7, 2)), "shape"), (np.zeros((3, 8)), "shape"),
                                          (np.full((2, 8, 2), np.inf), "inf")])
def test_bad_history_raises_value_error(predictor, bad, message):
    with pytest.raises(ValueError, match=message):
        predictor.predict(bad)


def test_load_errors_are_one_exception_type(tmp_path, model_file):
    with pytest.raises(ModelLoadError, match="no such"):
        Predictor.load(tmp_path / "missing.pt")
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(model_file.read_bytes()[:1000])
    with pytest.raises(ModelLoadError):
        Predictor.load(corrupt)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other)
    with pytest.raises(ModelLoadError, match="not a causal_predict_ros model"):
        Predictor.load(other)
    blob = torch.load(model_file, weights_only=True)
    blob["config"]["d_model"] = 32
    wrong = tmp_path / "wrong.pt"
    torch.save(blob, wrong)
    with pytest.raises(ModelLoadError, match="incompatible"):
        Predictor.load(wrong)
    blob["format_version"] = 99
    torch.save(blob, wrong)
    with pytest.raises(ModelLoadError, match="version"):
        Predictor.load(wrong)


class _Exploit:
    def __reduce__(self):
        return (open, ("/tmp/causal_predict_pwned", "w"))


def test_loading_never_runs_code(tmp_path):
    evil = tmp_path / "evil.pt"
    torch.save({"format": checkpoint.FORMAT, "payload": _Exploit()}, evil)
    import os
    if os.path.exists("/tmp/causal_predict_pwned"):
        os.remove("/tmp/causal_predict_pwned")
    with pytest.raises(ModelLoadError):
        Predictor.load(evil)
    assert not os.path.exists("/tmp/causal_predict_pwned")


def test_weight_average_is_the_mean_of_one_networks_weights(tmp_path):
    paths = []
    for seed in (0, 1):
        torch.manual_seed(seed)
        paths.append(tmp_path / f"m{seed}.pt")
        checkpoint.save(paths[-1], Forecaster(ModelConfig()), {"method": "baseline", "seed": seed})
    model, meta = checkpoint.average(paths)
    a, b = (checkpoint.read(p)["state_dict"] for p in paths)
    for name, value in model.state_dict().items():
        assert torch.allclose(value, (a[name] + b[name]) / 2)
    assert any(not torch.equal(a[k], b[k]) for k in a)           # two different networks' weights
    assert meta == {"method": "baseline", "averaged_from": [str(p) for p in paths],
                    "members": [{"method": "baseline", "seed": 0}, {"method": "baseline", "seed": 1}]}
    assert not model.training
    checkpoint.save(tmp_path / "other.pt", Forecaster(ModelConfig(d_model=32)))
    with pytest.raises(ModelLoadError, match="another network"):
        checkpoint.average([paths[0], tmp_path / "other.pt"])


def test_shipped_model_names_resolve(tmp_path, monkeypatch, model_file):
    from causal_predict_ros.model import predictor as module
    (tmp_path / "mine.pt").write_bytes(model_file.read_bytes())
    monkeypatch.setattr(module, "MODELS_DIR", tmp_path)
    assert module.resolve_model("mine") == tmp_path / "mine.pt"
    assert module.resolve_model("mine.pt") == tmp_path / "mine.pt"
    assert Predictor.load("mine").metadata == {"note": "test"}


def test_forecasting_one_agent_equals_its_row_of_all(predictor):
    batch = np.stack([_scene(5, seed=s) for s in range(3)])
    full = predictor.forecast(batch)
    # Equal up to float32 rounding: the one agent's last social layer runs as a smaller product.
    assert np.allclose(predictor.forecast(batch, agent=2), full[:, 2], atol=1e-4)


@pytest.mark.parametrize("network", list(NETWORKS.values()), ids=list(NETWORKS))
def test_encoding_one_agent_equals_its_row_of_all(network):
    # The regulariser encodes counterfactual scenes for the ego alone: the last social layer then
    # runs one query; every variant and a partial history must give that agent's row of the whole.
    torch.manual_seed(2)
    model = Forecaster(ModelConfig(**network)).eval()
    h = _scene(6, seed=3)
    h[0, :2] = np.nan
    hist = torch.from_numpy(np.nan_to_num(h).astype(np.float32))[None]
    valid = torch.from_numpy(np.isfinite(h).all(-1))[None]
    keep = torch.ones(1, 3, 6, dtype=torch.bool)
    keep[0, 1, 4], keep[0, 2, 1] = False, False
    with torch.no_grad():
        whole = model.encode(hist, valid, keep)[0]
        for agent in (0, 3):
            alone = model.encode(hist, valid, keep, only=agent)[0]
            assert alone.shape == (1, 3, 1, 8, 64)
            assert (alone[:, :, 0] - whole[:, :, agent]).abs().max() < 1e-5


@pytest.mark.parametrize("layers", [1, 2])
def test_inference_decoder_shortcut_equals_the_layers(layers):
    torch.manual_seed(4)
    model = Forecaster(ModelConfig(decoder_layers=layers)).eval()
    memory, pad = torch.randn(1, 2, 5, 8, 64), torch.zeros(1, 5, 8, dtype=torch.bool)
    pad[0, 1, :3] = True
    with torch.no_grad():
        shortcut, _ = model.decode(memory, pad)
        model.training = True          # the layer-by-layer path; the layers themselves stay in eval mode
        stock, _ = model.decode(memory, pad)
    assert (shortcut - stock).abs().max() < 1e-6


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator")
def test_retaining_freed_memory_leaves_repeated_removal_passes_unchanged(model_file):
    # The allocator setting only keeps freed blocks for reuse: every call on reused memory gives the same
    # numbers as the first. (Its point, no page faults on each pass, is a measurement:
    # bench/bench_predict.py --allocator, docs/benchmarks/predict_allocator.json.)
    p = Predictor.load(model_file)
    assert allocator.retain_freed_memory()
    h = _scene(12, seed=4)
    first = p.predict(h)
    for _ in range(5):
        again = p.predict(h)
        np.testing.assert_array_equal(again.forecasts, first.forecasts)
        np.testing.assert_array_equal(again.effects, first.effects)


def test_velocity_residual_forecasts_constant_velocity_from_a_silent_decoder():
    torch.manual_seed(0)
    model = Forecaster(ModelConfig(social_radius=(3.0, 1.5), velocity_residual=True)).eval()
    with torch.no_grad():
        for p in model.head.parameters():
            p.zero_()                     # the decoder's offsets are 0: what is left is the residual's base
    h = _scene(5, seed=4)
    h[2, :5] = np.nan                     # a late start
    h[3, :7] = np.nan                     # observed once: stands still
    h[4, 6] = np.nan                      # a missed step: the velocity over the gap
    expect = []
    for a in range(5):
        seen = np.flatnonzero(np.isfinite(h[a, :, 0]))
        vel = (h[a, seen[-1]] - h[a, seen[-2]]) / (seen[-1] - seen[-2]) if len(seen) > 1 else 0.0
        expect.append(h[a, seen[-1]] + vel * np.arange(1, 13)[:, None])
    np.testing.assert_allclose(Predictor(model).predict(h, effects=False).forecasts, np.array(expect), atol=1e-4)


def test_velocity_residual_forecasting_one_agent_equals_its_row_of_all():
    torch.manual_seed(2)
    model = Forecaster(ModelConfig(social_radius=(3.0, 1.5), velocity_residual=True)).eval()
    h = np.stack([_scene(5, seed=5), _scene(5, seed=6)])
    h[0, 1, :4] = np.nan
    full = Predictor(model).forecast(h)
    for k in range(5):
        np.testing.assert_allclose(Predictor(model).forecast(h, agent=k), full[:, k], atol=1e-5)


@pytest.mark.parametrize("bad, message", [({"velocity_residual": "false"}, "velocity_residual"),
                                          ({"effect_prior_steps": 5}, "needs a rollout prior")])
def test_model_options_that_would_be_ignored_are_config_errors(bad, message):
    from causal_predict_ros.errors import ConfigError
    with pytest.raises(ConfigError, match=message):
        ModelConfig.from_dict(bad)
