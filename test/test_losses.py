"""The regularisers' edge cases: the ranking sign, and scenes without pairs contributing exactly zero."""
import numpy as np
import torch

from causal_predict_ros.train.losses import contrastive_loss, cosine_distance, effect_loss, ranking_hinge, ranking_loss


def _unit(v):
    return torch.nn.functional.normalize(torch.tensor(v, dtype=torch.float32), dim=-1)


def test_ranking_penalises_a_larger_effect_with_a_smaller_distance():
    anchor = _unit([[1.0, 0.0]])
    near, far = _unit([0.99, 0.14]), _unit([0.0, 1.0])
    effects = torch.tensor([[0.1, 0.4]])
    valid = torch.ones(1, 2, dtype=torch.bool)
    right = ranking_loss(anchor, torch.stack([near, far])[None], effects, valid)   # bigger effect, farther
    wrong = ranking_loss(anchor, torch.stack([far, near])[None], effects, valid)   # bigger effect, nearer
    assert right == 0.0
    assert wrong > 0.5
    d = cosine_distance(anchor, torch.stack([far, near])[None])[0]
    assert torch.isclose(wrong, d[0] - d[1] + 0.001)


def test_ranking_pairs_respect_the_effect_gap():
    anchor = _unit([[1.0, 0.0]])
    cf = torch.stack([_unit([0.0, 1.0]), _unit([1.0, 0.01])])[None]
    valid = torch.ones(1, 2, dtype=torch.bool)
    assert ranking_loss(anchor, cf, torch.tensor([[0.1, 0.2]]), valid) == 0.0      # gap 0.1 < 0.2: no pair
    assert ranking_loss(anchor, cf, torch.tensor([[0.1, 0.7]]), valid) == 0.0      # gap 0.6 > 0.5: no pair
    assert ranking_loss(anchor, cf, torch.tensor([[0.1, 0.4]]), valid) > 0.0


def test_ranking_hinge_by_hand_zero_when_ordered_beyond_the_margin_positive_otherwise():
    # Effects 0.1, 0.4, 0.7: the pairs (0, 1) and (1, 2) have gaps 0.3, inside [0.2, 0.5]; (0, 2) has 0.6,
    # outside. Each pair costs max(0, d_i - d_j + margin); a scene's loss is the mean over its pairs.
    effects = torch.tensor([[0.1, 0.4, 0.7]])
    valid = torch.ones(1, 3, dtype=torch.bool)
    ordered = torch.tensor([[0.1, 0.2, 0.3]])             # each pair ordered by 0.1, more than the margin
    assert ranking_hinge(ordered, effects, valid).item() == 0.0
    reversed_ = torch.tensor([[0.3, 0.2, 0.1]])           # each pair costs 0.1 + 0.001
    assert torch.isclose(ranking_hinge(reversed_, effects, valid), torch.tensor(0.101))
    barely = torch.tensor([[0.1, 0.1005, 0.3]])           # pair (0, 1) ordered by less than the margin
    assert torch.isclose(ranking_hinge(barely, effects, valid), torch.tensor((0.001 - 0.0005) / 2), atol=1e-7)
    # A larger margin: pair (0, 1) ordered by 0.03 costs 0.05 - 0.03; pair (1, 2), ordered by 0.17, nothing.
    assert torch.isclose(ranking_hinge(torch.tensor([[0.1, 0.13, 0.3]]), effects, valid, margin=0.05),
                         torch.tensor(0.02 / 2), atol=1e-7)
    # Two scenes: the batch loss is the mean of the scenes' losses.
    both = ranking_hinge(torch.cat([reversed_, ordered]), effects.repeat(2, 1), valid.repeat(2, 1))
    assert torch.isclose(both, torch.tensor(0.101 / 2))
    # The pair (0, 2), outside the gap window, does not count: here it would cost 0.401 (the mean of three
    # pairs 0.301); only (0, 1), ordered, and (1, 2), reversed by 0.5, make the loss.
    assert torch.isclose(ranking_hinge(torch.tensor([[0.5, 0.6, 0.1]]), effects, valid), torch.tensor(0.501 / 2))


def test_the_paper_hinge_falls_when_every_distance_shrinks_the_relative_one_does_not():
    # The degenerate way to meet the paper's hinge: a wrongly ordered scene scaled down 100x.
    d = torch.tensor([[0.30, 0.10, 0.20]])              # the largest effect has the smallest distance
    effects = torch.tensor([[0.1, 0.5, 0.3]])
    valid = torch.tensor([[True, True, False]])          # the third counterfactual is padding
    assert ranking_hinge(d / 100, effects, valid) < ranking_hinge(d, effects, valid) / 10
    scaled, whole = (ranking_hinge(x, effects, valid, relative=True) for x in (d / 100, d))
    assert whole > 0.5 and torch.isclose(scaled, whole)
    assert torch.isclose(whole, (0.30 - 0.10) / 0.20 + torch.tensor(0.001))   # over the valid mean 0.2
    right = torch.tensor([[0.10, 0.30, 0.20]])
    assert ranking_hinge(right, effects, valid, relative=True) == 0.0


def test_scenes_without_pairs_contribute_exactly_zero_with_gradient():
    anchor = _unit([[1.0, 0.0], [0.0, 1.0]]).requires_grad_()
    cf = torch.stack([_unit([[0.0, 1.0], [1.0, 0.0]]), _unit([[1.0, 0.0], [0.0, 1.0]])], 1).requires_grad_()
    effects = torch.tensor([[0.1, 0.4], [0.1, 0.11]])       # scene 1 has no pair
    valid = torch.ones(2, 2, dtype=torch.bool)
    both = ranking_loss(anchor, cf, effects, valid)
    alone = ranking_loss(anchor[:1], cf[:1], effects[:1], valid[:1])
    assert torch.isclose(both, alone / 2)                   # scene 1 adds exactly zero to the mean
    none = ranking_loss(anchor[1:], cf[1:], effects[1:], valid[1:])
    assert none.item() == 0.0 and torch.isfinite(none)
    none.backward()
    assert torch.isfinite(anchor.grad).all()
    relative = ranking_loss(anchor[1:], cf[1:], effects[1:], valid[1:], relative=True)
    assert relative.item() == 0.0
    assert ranking_loss(anchor, cf, effects, torch.zeros(2, 2, dtype=torch.bool)).item() == 0.0


def test_contrastive_prefers_non_causal_close_and_causal_far():
    anchor = _unit([[1.0, 0.0]])
    close, away = _unit([1.0, 0.05]), _unit([-1.0, 0.1])
    valid = torch.ones(1, 2, dtype=torch.bool)
    effects = torch.tensor([[0.0, 0.5]])                    # first non-causal, second causal
    good = contrastive_loss(anchor, torch.stack([close, away])[None], effects, valid)
    bad = contrastive_loss(anchor, torch.stack([away, close])[None], effects, valid)
    assert good < bad
    ambiguous_only = torch.tensor([[0.05, 0.06]])
    assert contrastive_loss(anchor, torch.stack([close, away])[None], ambiguous_only, valid).item() == 0.0
    no_causal = torch.tensor([[0.0, 0.01]])
    assert contrastive_loss(anchor, torch.stack([close, away])[None], no_causal, valid).item() == 0.0


def test_late_starts_hide_a_prefix_of_neighbours_never_the_ego():
    from causal_predict_ros.train.loop import late_starts
    rng = np.random.default_rng(0)
    hidden = late_starts((500, 6), 0.3, rng)
    assert not hidden[:, 0].any()
    # hidden steps are a prefix, at least one step stays observed
    assert (np.diff(hidden.astype(int), axis=-1) <= 0).all() and not hidden[..., -1].any()
    share = hidden[:, 1:].any(-1).mean()
    assert 0.25 < share < 0.35
    assert not late_starts((10, 6), 0.0, rng).any()


def test_effect_loss_scores_how_far_a_removal_moves_each_forecast():
    g = torch.Generator().manual_seed(0)
    future = torch.randn(2, 3, 12, 2, generator=g)
    cf_future = future.clone()
    cf_future[:, 0] += torch.tensor([0.3, -0.4])           # the removal moves agent 0 by 0.5 m
    mask = torch.ones(2, 3, dtype=torch.bool)
    factual = torch.randn(2, 3, 12, 2, generator=g)        # forecasts far from the futures: no matter
    moved = factual.clone()
    moved[:, 0] += torch.tensor([-0.5, 0.0])               # as far, in another direction: magnitudes only
    assert float(effect_loss(factual, moved, future, cf_future, mask)) < 1e-6
    # Predicting no change misses agent 0 by 0.5 m: a third of the agents, 0.5 / 3 on average.
    assert abs(float(effect_loss(factual, factual, future, cf_future, mask)) - 0.5 / 3) < 1e-5
    mask[:, 0] = False                                     # agents without both futures do not count
    assert float(effect_loss(factual, factual, future, cf_future, mask)) < 1e-6
    cf_future[:, 1] = float("nan")                         # ... even when their futures are NaN
    mask[:, 1] = False
    assert torch.isfinite(effect_loss(factual, factual, future, cf_future, mask))
