"""The simulator node's continuous crowd and its present-removal ground truth."""
import numpy as np
import pytest

from causal_predict_ros.constants import PRED_FRAMES
from causal_predict_ros.sim.engine import rollout
from causal_predict_ros.sim.live import LiveCrowd
from causal_predict_ros.sim.params import SimParams


def test_arrivals_are_replaced_with_new_ids_so_the_crowd_never_empties():
    live = LiveCrowd("open_area", seed=1, tick=0.1)
    start = live.present.sum()
    seen_ids = set(live.tracks()[0].tolist())
    for _ in range(900):                                   # 90 s: every first walker has arrived
        live.step()
        ids = live.tracks()[0]
        assert len(set(ids.tolist())) == len(ids)
        seen_ids |= set(ids.tolist())
        assert live.present.sum() >= start - 2
    assert live.replaced >= start
    assert len(seen_ids) == start + live.replaced           # a replacement never reuses an id
    assert abs(live.time - 90.0) < 1e-6


def test_ground_truth_equals_resimulating_without_each_agent():
    live = LiveCrowd("open_area", seed=2, tick=0.1)
    for _ in range(40):
        live.step()
    gt = live.ground_truth()
    slots = np.flatnonzero(live.present)
    factual, _ = rollout(live.crowd.copy(), PRED_FRAMES, SimParams())
    for col, j in enumerate(slots[:4]):
        variant = live.crowd.copy()
        variant.remove(np.array([j]))
        cf, _ = rollout(variant, PRED_FRAMES, SimParams())
        expect = np.linalg.norm(cf[0, slots] - factual[0, slots], axis=-1).mean(-1)
        others = np.arange(len(slots)) != col
        np.testing.assert_allclose(gt.effects[others, col], expect[others], atol=1e-9)
    assert np.isnan(np.diag(gt.effects)).all()
    assert (gt.category[np.nan_to_num(gt.effects) >= 0.1] >= 2).all()
    np.testing.assert_array_equal(gt.ids, live.tracks()[0])


def test_unknown_scenario_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown scenario"):
        LiveCrowd("mall", seed=0)


def test_warmup_hands_out_the_crowd_it_would_have_after_that_long():
    warm = LiveCrowd("open_area", 3, tick=0.1, warmup=20.0)
    cold = LiveCrowd("open_area", 3, tick=0.1)
    for _ in range(200):
        cold.step()
    assert abs(warm.time - 20.0) < 1e-9 and warm.replaced == cold.replaced > 0
    a, b = warm.tracks(), cold.tracks()
    assert np.array_equal(a[0], b[0]) and np.allclose(a[1], b[1])


def test_a_walker_held_up_is_replaced_after_held_up_seconds_and_not_before():
    from causal_predict_ros.sim.live import HELD_UP_SECONDS
    live = LiveCrowd("open_area", seed=4, tick=0.1)
    slot = int(np.flatnonzero(live.present & (live.crowd.leader[0] < 0))[0])
    pin, held = live.crowd.pos[0, slot].copy(), int(live.ids[slot])
    live.crowd.goal[0, slot] = pin + np.array([20.0, 0.0])   # far: it cannot arrive while held
    while live.time < HELD_UP_SECONDS - 0.5:
        live.crowd.pos[0, slot] = pin                         # boxed in: every step starts where it was
        live.step()
        assert held in live.tracks()[0].tolist()
    while held in live.tracks()[0].tolist():
        assert live.time < HELD_UP_SECONDS + 0.5
        live.crowd.pos[0, slot] = pin
        before = live.held_up
        live.step()
    assert live.held_up == before + 1 and live.present[slot] and live.ids[slot] != held
    newcomer = int(live.ids[slot])
    for _ in range(30):                                       # the new walker's clock starts at its spawn
        live.step()
    assert newcomer in live.tracks()[0].tolist()


def test_a_slot_without_a_free_start_is_filled_when_one_frees():
    live = LiveCrowd("open_area", seed=5, tick=0.1)
    slot = int(np.flatnonzero(live.present & (live.crowd.leader[0] < 0))[0])
    n = int(live.present.sum())
    live.crowd.remove(np.array([slot]))
    live.vacant.add(slot)                                     # as after a spawn that found no free start
    live.step()
    assert live.present[slot] and slot not in live.vacant and int(live.present.sum()) >= n
