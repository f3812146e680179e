"""Probe: the rollout prior's visibility memory, alone and in the shipped effect head.

    NUMBA_NUM_THREADS=1 .venv/bin/python docs/notebook/probes/prior_memory.py alone OPEN
    NUMBA_NUM_THREADS=1 .venv/bin/python docs/notebook/probes/prior_memory.py head OPEN DENSITY [MODEL]
    NUMBA_NUM_THREADS=1 .venv/bin/python docs/notebook/probes/prior_memory.py ensemble OPEN DENSITY
    NUMBA_NUM_THREADS=1 .venv/bin/python docs/notebook/probes/prior_memory.py indirect OPEN [OPEN ...]
    NUMBA_NUM_THREADS=1 .venv/bin/python docs/notebook/probes/prior_memory.py dating OPEN DENSITY

Before 2026-12-20 the prior's rollout started with nobody seen, and took the simulator's visibility memory
(80 steps) in its own coarser steps (3.2 s at 10 a frame, 6.4 s at 5). ``before`` rebuilds that rollout
here; ``after`` is sim/prior.py (memory of 1.6 s, seeded from the observed frames). ``alone`` scores guess 1
by itself on the ego's rows (with goal-direction ensembles, not taken); ``head`` scores MODEL's head
(default synthetic_effect_head) with either prior, by tools/effect_targets.py's scorecard; ``ensemble``
the shipped head with a goal ensemble's mean as its second guess; ``indirect`` how the shipped head's
estimates sit against the truth by category; ``dating`` a sighting dated half a frame later, a fifth frame
counted (agreement with the simulator's memory, the prior alone, the shipped head).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from causal_predict_ros.constants import DIRECT_CAUSAL, EGO, FRAME_DT, INDIRECT_CAUSAL, NON_CAUSAL, PRED_FRAMES
from causal_predict_ros.evaluation.metrics import against_zero
from causal_predict_ros.sim import prior as sim_prior
from causal_predict_ros.sim.engine import Crowd
from causal_predict_ros.sim.labels import present_removal
from causal_predict_ros.sim.params import SimParams
from causal_predict_ros.sim.scene_set import load_scenes


def rollout_start(h: np.ndarray):
    """What sim/prior.py starts each agent with: present, last position, last velocity, displacement."""
    valid = np.isfinite(h).all(-1)
    pos = np.nan_to_num(h[:, :, -1])
    both = valid[:, :, -1] & valid[:, :, -2]
    vel = np.where(both[..., None], np.nan_to_num(h[:, :, -1] - h[:, :, -2]) / FRAME_DT, 0.0)
    first = np.argmax(valid, axis=-1)
    heading = pos - np.take_along_axis(np.nan_to_num(h), first[..., None, None], 2)[:, :, 0]
    return valid[:, :, -1], pos, vel, heading


def before(history: np.ndarray, guesses: int = 1, steps_per_frame: int = 10) -> np.ndarray:
    """(B, N, N, guesses): the prior as it was before 659504c (nobody remembered, the memory counted in the
    rollout's own steps)."""
    h = np.asarray(history, np.float64)
    present, pos, vel, heading = rollout_start(h)
    p = SimParams(dt=FRAME_DT / steps_per_frame, steps_per_frame=steps_per_frame)
    out = []
    for direction in [heading, vel][:guesses]:
        crowd = Crowd.from_arrays(pos, vel, sim_prior.ahead(pos, direction), present)
        out.append(np.nan_to_num(present_removal(crowd, PRED_FRAMES, p)[3]))
    return np.stack(out, -1).astype(np.float32)


def after_ensemble(history: np.ndarray, steps_per_frame: int, angles) -> np.ndarray:
    """sim/prior.py's guess 1 with its goal direction turned by each of ``angles`` degrees."""
    h = np.asarray(history, np.float64)
    out = []
    for a in angles:
        c, s = np.cos(np.deg2rad(a)), np.sin(np.deg2rad(a))
        turn = np.array([[c, s], [-s, c]])          # a row vector @ turn: turned by a degrees
        # Only the goal's direction changes: sim/prior.py's goal rule, swapped for one that turns it first.
        original = sim_prior.ahead
        sim_prior.ahead = lambda pos, d, turn=turn, original=original: original(pos, d @ turn)
        try:
            out.append(sim_prior.prior_effects(h, 1, steps_per_frame)[..., 0])
        finally:
            sim_prior.ahead = original
    return np.stack(out, -1)


def alone_scores(est: np.ndarray, scenes) -> dict:
    """The issue's scorecard of an estimate (B, N, N) on the ego's rows of a present set."""
    true, cat = scenes.effects[:, EGO].astype(float), scenes.category[:, EGO]
    m = np.isfinite(true) & scenes.present
    m[:, EGO] = False
    t, e, c = true[m], est[:, EGO][m], cat[m]
    s = against_zero(t, e, c)
    return {"auc": s["auc"], "spearman": s["spearman"], "ace_nc": s["ace_nc"], "dc_over_zero": s["dc_vs_zero"],
            "ic_over_zero": s["ic_vs_zero"], "ic_pairs": int((c == INDIRECT_CAUSAL).sum())}


def score_alone(name: str, est: np.ndarray, scenes, width: int = 36) -> dict:
    s = alone_scores(est, scenes)
    print(f"{name:{width}s} AUC {s['auc']:.3f} Spearman {s['spearman']:.3f} ACE-NC {s['ace_nc']:.4f} "
          f"DC/zero {s['dc_over_zero']:.3f} IC/zero {s['ic_over_zero']:.3f} ({s['ic_pairs']} IC pairs)", flush=True)
    return s


def alone(path: str) -> None:
    scenes = load_scenes(path)
    h = scenes.past.astype(np.float64)
    for steps in (10, 5):
        score_alone(f"before, {steps} steps", before(h, 1, steps)[..., 0], scenes)
        score_alone(f"after, {steps} steps", sim_prior.prior_effects(h, 1, steps)[..., 0], scenes)
    for angles in ((-10, 0, 10), (-20, -10, 0, 10, 20)):
        ens = after_ensemble(h, 10, angles)
        score_alone(f"after, 10 steps, goals turned {angles[-1]} deg, mean", ens.mean(-1), scenes)
        score_alone(f"after, 10 steps, goals turned {angles[-1]} deg, median", np.median(ens, -1), scenes)


def _displacement_and_mean(angles):
    def rule(history, guesses, steps_per_frame):
        ens = after_ensemble(history, steps_per_frame, angles)
        return np.stack([ens[..., list(angles).index(0)], ens.mean(-1)], -1).astype(np.float32)
    return rule


def ensemble(open_area: str, density: str) -> None:
    head(open_area, density, rules=[(f"goal ensemble {a[-1]} deg", _displacement_and_mean(a))
                                    for a in ((-20, -10, 0, 10, 20), (-30, -15, 0, 15, 30))])


def indirect(*paths: str) -> None:
    from causal_predict_ros.constants import INDIRECT_CAUSAL
    from causal_predict_ros.evaluation.metrics import evaluate
    from causal_predict_ros.model.predictor import Predictor
    predictor = Predictor.load("synthetic_effect_head", threads=1)
    for path in paths:
        pairs = evaluate(predictor, load_scenes(path))["_pairs"]
        for name, code in (("NC", NON_CAUSAL), ("DC", DIRECT_CAUSAL), ("IC", INDIRECT_CAUSAL)):
            k = pairs["category"] == code
            t, e = pairs["true"][k], pairs["estimated"][k]
            print(f"{path} {name}: {k.sum()} pairs, true mean {t.mean():.3f}, estimated mean {e.mean():.3f}, "
                  f"below half the truth {np.mean(e < 0.5 * t):.2f}", flush=True)


def midpoint_sightings(history: np.ndarray, p: SimParams) -> np.ndarray:
    """sim/prior.last_sightings with a sighting at lag L >= 1 dated at L - 0.5 frames, and lag 4 counted."""
    from causal_predict_ros.sim.engine import NEVER
    from causal_predict_ros.sim.visibility import memory_frames, seen
    T = history.shape[2]
    frames = min(T, memory_frames(p) + 1)
    lag = frames - 1 - np.arange(frames)
    when = np.where(lag > 0, -np.round((lag - 0.5) * p.steps_per_frame), 0).astype(np.int64)
    return np.where(seen(history, p)[:, :, T - frames:], when[:, None], NEVER).max(axis=2)


def dating(open_area: str, density: str) -> None:
    from causal_predict_ros.sim import scenarios
    from causal_predict_ros.sim.engine import rollout
    crowd = Crowd.from_arrays(*scenarios.sample_batch("open_area", 20, np.random.default_rng(4)))
    traj, _ = rollout(crowd, 8, SimParams())
    pairs = crowd.present[:, :, None] & crowd.present[:, None, :] & ~np.eye(crowd.shape[1], dtype=bool)
    remembered = crowd.step_count - crowd.last_seen < SimParams().visibility_window
    p = sim_prior.params(10)
    for name, rule in (("at the frame", sim_prior.last_sightings), ("half a frame later", midpoint_sightings)):
        print(f"sighting dated {name}: agrees with the simulator's memory on "
              f"{(remembered == (-rule(traj, p) < p.visibility_window))[pairs].mean():.4f} of the pairs")
    scenes = load_scenes(open_area)
    h = scenes.past.astype(np.float64)
    score_alone("prior alone, 5 steps, dated at the frame", sim_prior.prior_effects(h, 1, 5)[..., 0], scenes)
    shipped = sim_prior.last_sightings
    sim_prior.last_sightings = midpoint_sightings
    try:
        score_alone("prior alone, 5 steps, half a frame later", sim_prior.prior_effects(h, 1, 5)[..., 0], scenes)
        head(open_area, density, rules=[("dated half a frame later", sim_prior.prior_effects)])
    finally:
        sim_prior.last_sightings = shipped


def head(open_area: str, density: str, model: str = "synthetic_effect_head", rules=None) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tools"))
    from effect_targets import score

    import causal_predict_ros.model.predictor as predictor_module
    current = predictor_module.prior_effects
    for name, rule in rules or (("before", before), ("after", current)):
        predictor_module.prior_effects = rule
        try:
            predictor = predictor_module.Predictor.load(model, threads=1)
            for label, data in (("open area", open_area), ("density", density)):
                m = score(predictor, Path(data))
                print(f"{model} head, prior {name}, {label}: ADE {m['ade']:.3f} ACE-NC {m['ace_nc']:.4f} "
                      f"AUC {m['auc']:.3f} Spearman {m['spearman']:.3f} DC/zero {m['dc_vs_zero']:.3f} "
                      f"IC/zero {m['ic_vs_zero']:.3f}", flush=True)
        finally:
            predictor_module.prior_effects = current


if __name__ == "__main__":
    {"alone": alone, "head": head, "ensemble": ensemble, "indirect": indirect,
     "dating": dating}[sys.argv[1]](*sys.argv[2:])
