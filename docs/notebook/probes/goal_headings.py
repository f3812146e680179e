"""Probe: what the rollout prior lacks most (goals, leaders, velocities), and how near each heading rule gets.

    NUMBA_NUM_THREADS=2 .venv/bin/python docs/notebook/probes/goal_headings.py oracle OPEN
    NUMBA_NUM_THREADS=2 .venv/bin/python docs/notebook/probes/goal_headings.py rules OPEN [MODEL_WITH_HEADING_NET]
    NUMBA_NUM_THREADS=1 .venv/bin/python docs/notebook/probes/goal_headings.py head OPEN DENSITY MODEL [RULE ...]

``oracle``: guess 0 of the prior alone (ego rows, sim/prior.py's rollout from the present) with each
unknown replaced by the simulator's own value: the goals (a follower's: its leader's position, which it
tracks), the followers, the present velocity, the visibility memory, and the simulator's ORCA step. The
true state comes from replaying each scene from its stored initial state (checked against the stored
past). ``rules``: each heading rule's angle from the true goal direction (percentiles over agents
observed now, followers apart) and guess 0 alone with it; ``true direction`` is the oracle's.
``head``: MODEL's effect head (tools/effect_targets.py's scores) reading the prior with each RULE
(default: the model's own and ``true``, the oracle's directions). The last line is the rows as JSON.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from causal_predict_ros.constants import FRAME_DT, OBS_FRAMES, PRED_FRAMES
from causal_predict_ros.sim import dataset, headings
from causal_predict_ros.sim import prior as sim_prior
from causal_predict_ros.sim.engine import Crowd, rollout
from causal_predict_ros.sim.labels import present_removal
from causal_predict_ros.sim.params import SimParams
from causal_predict_ros.sim.scene_set import load_scenes

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tools"))
from prior_memory import score_alone  # noqa: E402  (a probe beside this one)


class Truth:
    """The simulator's own state of each scene at the present, replayed from the stored initial state."""

    def __init__(self, path: str):
        self.scenes = load_scenes(path)
        raw = dataset.load(Path(path))
        crowd = Crowd.from_arrays(raw["positions"], raw["velocities"], raw["goals"], raw["present"], raw["leader"])
        past, _ = rollout(crowd, OBS_FRAMES, SimParams())
        self.h = self.scenes.past.astype(np.float64)
        gap = float(np.nanmax(np.abs(past - self.h)))
        assert gap < 1e-4, f"the replayed past is {gap} m from the stored one"
        self.crowd = crowd                          # at the present: goals, velocities, memory, step count
        self.valid = np.all(np.isfinite(self.h), -1)
        self.pos = np.nan_to_num(self.h[:, :, -1])
        both = self.valid[:, :, -1] & self.valid[:, :, -2]
        self.vel = np.where(both[..., None], np.nan_to_num(self.h[:, :, -1] - self.h[:, :, -2]) / FRAME_DT, 0.0)
        self.direction = crowd.goal - self.pos      # the true goal direction (a follower's: to its leader)

    def guess0(self, heading=None, goals=None, vel=None, leader=None, steps: int | None = 5,
               memory: bool = False) -> np.ndarray:
        """Guess 0's effects (B, N, N) with the given parts (the prior's own where None)."""
        p = sim_prior.params(steps) if steps else SimParams()
        if goals is None:
            goals = headings.ahead(self.pos, headings.goal_heading(self.h) if heading is None else heading)
        c = Crowd.from_arrays(self.pos, self.vel if vel is None else vel, goals, self.valid[:, :, -1], leader)
        if memory:
            c.last_seen[:], c.step_count = self.crowd.last_seen, self.crowd.step_count
        else:
            c.last_seen[:] = sim_prior.last_sightings(self.h, p)
        return np.nan_to_num(present_removal(c, PRED_FRAMES, p)[3])


def oracle(path: str) -> dict:
    t = Truth(path)
    goals, leader, vel = t.crowd.goal, t.crowd.leader, t.crowd.vel
    nobody = np.full_like(leader, -1)
    true_dir = headings.ahead(t.pos, t.direction)           # the true direction, the prior's goal distance
    rows = {}
    for steps in (5, None):
        tag = f"{steps or 20} ORCA steps a frame"
        rows[f"the prior's own ({tag})"] = t.guess0(steps=steps)
        rows[f"true goals and followers ({tag})"] = t.guess0(goals=goals, leader=leader, steps=steps)
        rows[f"true present velocity ({tag})"] = t.guess0(vel=vel, steps=steps)
        rows[f"true goals, followers and velocity ({tag})"] = t.guess0(goals=goals, leader=leader, vel=vel,
                                                                      steps=steps)
    rows["true goal direction, no followers (5)"] = t.guess0(goals=true_dir, leader=nobody)
    rows["true goal direction and followers (5)"] = t.guess0(goals=true_dir, leader=leader)
    rows["true followers only (5)"] = t.guess0(leader=leader)
    rows["everything true, memory too (20)"] = t.guess0(goals=goals, leader=leader, vel=vel, steps=None, memory=True)
    return {name: score_alone(name, est, t.scenes, 48) for name, est in rows.items()}


def _angles(d: np.ndarray, t: Truth, mask: np.ndarray) -> dict:
    cos = np.sum(d * t.direction, -1) / (np.linalg.norm(d, axis=-1) * np.linalg.norm(t.direction, axis=-1) + 1e-9)
    deg = np.degrees(np.arccos(np.clip(cos, -1, 1)))[mask]
    return {f"p{q}": float(np.percentile(deg, q)) for q in (50, 75, 90, 99)}


def rules(path: str, model: str | None) -> dict:
    t = Truth(path)
    directions = {"displacement": headings.goal_heading(t.h), "full_speed": headings.goal_heading(t.h, "full_speed")}
    if model:
        from causal_predict_ros.model import checkpoint
        weights = checkpoint.load(Path(model))[0].heading_weights()
        directions["learned"] = headings.goal_heading(t.h, "learned", weights)
    directions["true direction"] = t.direction
    now = t.valid[:, :, -1]
    out = {}
    for name, d in directions.items():
        angles = {"walkers": _angles(d, t, now & (t.crowd.leader < 0)),
                  "followers": _angles(d, t, now & (t.crowd.leader >= 0))}
        print(f"{name:16s} angle to the goal, " + " | ".join(
            kind + ": " + " ".join(f"{k} {v:.1f}" for k, v in a.items()) for kind, a in angles.items()))
        alone = score_alone(f"  guess 0, {name}", t.guess0(heading=d), t.scenes, 32)
        out[name] = {"angles_deg": angles, "prior_alone": alone}
    return out


def head(open_area: str, density: str, model: str, chosen: list[str]) -> dict:
    from effect_targets import score

    from causal_predict_ros.model.predictor import Predictor
    predictor = Predictor.load(model, threads=1)
    cfg = predictor.model.cfg
    chosen = chosen or [cfg.effect_prior_heading, "true"]
    truths = {path: Truth(path) for path in (open_area, density)}
    real_goal_heading = headings.goal_heading
    out = {}
    for rule in chosen:
        if rule == "true":
            # Each scene's rows found by its ego's present position (the scorecard batches scenes).
            table = {t.h[s, 0, -1].astype(np.float32).tobytes(): t.direction[s] for t in truths.values()
                     for s in range(len(t.h))}

            def oracle_heading(h, rule="displacement", weights=None, table=table):
                d = real_goal_heading(h)
                for b in range(len(h)):
                    d[b] = table.get(h[b, 0, -1].astype(np.float32).tobytes(), d[b])
                return d
            sim_prior.goal_heading = oracle_heading
        else:
            predictor.model.cfg = type(cfg).from_dict({**cfg.to_dict(), "effect_prior_heading": rule})
        scores = {name: score(predictor, Path(path)) for name, path in (("open_area", open_area), ("density", density))}
        sim_prior.goal_heading, predictor.model.cfg = real_goal_heading, cfg
        for s in scores.values():
            s.pop("ace_by_quantile", None)
        o, d = scores["open_area"], scores["density"]
        print(f"{rule:13s} AUC {o['auc']:.4f} Spearman {o['spearman']:.3f} ACE-NC {o['ace_nc']:.4f} "
              f"ACE-DC {o['dc_vs_zero']:.4f}x ACE-IC {o['ic_vs_zero']:.4f}x | density AUC {d['auc']:.4f} "
              f"ACE-NC {d['ace_nc']:.4f} ACE-DC {d['dc_vs_zero']:.4f}x", flush=True)
        out[rule] = scores
    return out


def main(argv: list[str]) -> None:
    what, *args = argv
    if what == "oracle":
        result = oracle(args[0])
    elif what == "rules":
        result = rules(args[0], args[1] if len(args) > 1 else None)
    elif what == "head":
        result = head(args[0], args[1], args[2], args[3:])
    else:
        raise SystemExit(f"unknown probe {what!r}: oracle, rules or head")
    print(json.dumps({"probe": what, "args": args, "rows": result}, default=float))


if __name__ == "__main__":
    main(sys.argv[1:])
