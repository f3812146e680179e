"""Two models' raw effect estimates on the simulator's live crowd, side by side, with what the test sets
cannot show: how far each agent is from its goal, how long it has been tracked, and how wrong each
model's heading rule is about where it is going.

Runs the live crowd of ``--scenario`` (sim/live.py, the simulator node's, with the node's 30 s warm-up)
for ``--seconds``; every 4th tick (0.4 s) both models estimate the whole effect matrix on the same
history (tracking/'s, as the node builds it) and are paired with the simulator's `present` ground
truth. Prints and writes per-group errors (affected agent's distance to its goal, observed steps; the
affected agent and the neighbour slow, under live_jam.SLOW over its last frame, or not), each
heading rule's angle to the true goal, and how fast the walkers go, live and in the scene sets given
(``--sets``, at their present frame).

    .venv/bin/python docs/notebook/probes/live_gap.py runs/hd/QR.pt models/synthetic_effect_head.pt \
        [--scenario density] [--seconds 60] [--swap] [--no-held-up] [--sets SET ...] \
        [--out docs/results/live_jam/live_gap_density.json]
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import json
from pathlib import Path

import numpy as np
from live_jam import SLOW, without_held_up_rule  # a probe beside this one

from causal_predict_ros import Predictor
from causal_predict_ros.constants import DIRECT_CAUSAL, FRAME_DT, INDIRECT_CAUSAL, NON_CAUSAL, OBS_FRAMES
from causal_predict_ros.sim.headings import goal_heading
from causal_predict_ros.sim.live import LiveCrowd
from causal_predict_ros.tracking.online import OnlinePredictor

GOAL_BINS = (0.0, 2.0, 5.0, 10.0, np.inf)      # m from the affected agent to its goal
CATEGORIES = {"nc": NON_CAUSAL, "dc": DIRECT_CAUSAL, "ic": INDIRECT_CAUSAL}


def angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Degrees between direction vectors (..., 2)."""
    cos = (a * b).sum(-1) / np.maximum(np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1), 1e-9)
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def swapped(first: Predictor, second: Predictor) -> list[Predictor]:
    """Each model's head on the other's prior rule: the first's head with the second's heading rule and
    network, and the second's with the first's (to tell which of the two moves the estimates)."""
    out = []
    for head, rule_of in ((first, second), (second, first)):
        p = copy.copy(head)
        p.model = copy.copy(head.model)
        own, other = head.model.prior_settings(), rule_of.model.prior_settings()
        settings = dataclasses.replace(own, heading_rule=other.heading_rule, heading_weights=other.heading_weights)
        p.model.prior_settings = lambda settings=settings: settings      # this copy only
        out.append(p)
    return out


def collect(models: list[str], scenario: str, seconds: float, seed: int,
            swap: bool = False) -> tuple[dict, list[dict]]:
    predictors = [Predictor.load(m, threads=2) for m in models]
    if swap:
        predictors += swapped(*predictors)
    live = LiveCrowd(scenario, seed, tick=0.1, warmup=30.0)
    online = OnlinePredictor(predictors[0])
    pairs: dict[str, list] = {k: [] for k in ("est", "true", "cat", "goal_dist", "steps",
                                                        "speed_i", "speed_j")}
    agents: list[dict] = []
    crowd_speeds: list[np.ndarray] = []
    for k in range(int(round(seconds / live.tick))):
        live.step()
        ids, pos, _ = live.tracks()
        window = online.add(live.time, ids, pos)
        if k % 4:
            continue
        truth = live.ground_truth()
        slot_of = {int(i): s for s, i in zip(np.flatnonzero(live.present), live.ids[live.present])}
        row_of = {int(i): n for n, i in enumerate(truth.ids)}
        here = np.array([int(i) in row_of for i in window.ids], bool)
        hist = window.history[here]
        at = np.array([row_of[int(i)] for i in window.ids[here]], np.int64)
        slots = np.array([slot_of[int(i)] for i in window.ids[here]], np.int64)
        c = live.crowd
        to_goal = c.goal[0, slots] - c.pos[0, slots]
        walker = c.leader[0, slots] < 0
        steps = np.isfinite(hist).all(-1).sum(-1)
        moved = walker & (steps >= 2)               # speed as for the sets: the last observed displacement
        crowd_speeds.append(np.linalg.norm(hist[moved, -1] - hist[moved, -2], axis=-1) / FRAME_DT)
        for p in predictors:
            settings = p.model.prior_settings()
            rule = settings.heading_rule
            head = goal_heading(hist[None], rule, settings.heading_weights)[0]
            agents.append({"rule": rule,
                           "angle": angle(head, to_goal)[walker & (steps >= 2)].tolist(),
                           "goal_dist": np.linalg.norm(to_goal, axis=-1)[walker & (steps >= 2)].tolist()})
        est = np.stack([p.predict(hist).effects for p in predictors])
        true, cat = truth.effects[np.ix_(at, at)], truth.category[np.ix_(at, at)]
        off = ~np.eye(len(at), dtype=bool)
        gd = np.broadcast_to(np.linalg.norm(to_goal, axis=-1)[:, None], off.shape)
        st = np.broadcast_to(steps[:, None], off.shape)
        pairs["est"].append(est[:, off].T)
        pairs["true"].append(true[off])
        pairs["cat"].append(cat[off])
        pairs["goal_dist"].append(gd[off])
        pairs["steps"].append(st[off])
        speed = np.linalg.norm(hist[:, -1] - hist[:, -2], axis=-1) / FRAME_DT     # NaN: under two steps
        pairs["speed_i"].append(np.broadcast_to(speed[:, None], off.shape)[off])
        pairs["speed_j"].append(np.broadcast_to(speed[None, :], off.shape)[off])
    agents.append({"speeds": np.concatenate(crowd_speeds)})
    return {k: np.concatenate(v) for k, v in pairs.items()}, agents


def speeds(speed: np.ndarray) -> dict:
    """How jammed a crowd is: its walkers' speeds (m/s)."""
    return {"samples": int(len(speed)), "mean_m_s": float(speed.mean()), "p10_m_s": float(np.percentile(speed, 10)),
            "below_0.3_m_s": float((speed < SLOW).mean())}


def set_speeds(path: Path) -> dict:
    """The same for a scene set's walkers at its present frame (their last observed displacement)."""
    speed = []
    for shard in sorted(path.glob("shard_*.npz")):
        z = np.load(shard)
        tr, walker = z["trajectories"], z["present"] & (z["leader"] < 0)
        speed.append((np.linalg.norm(tr[:, :, OBS_FRAMES - 1] - tr[:, :, OBS_FRAMES - 2], axis=-1) / FRAME_DT)[walker])
    return speeds(np.concatenate(speed))


def summarise(models: list[str], pairs: dict, agents: list[dict]) -> dict:
    """``models``: a name per estimator, in collect's order."""
    err = np.abs(pairs["est"] - pairs["true"][:, None])
    out: dict = {"models": models, "pairs": int(len(err)), "crowd": speeds(agents[-1]["speeds"]), "groups": []}
    agents = agents[:-1]
    finite = np.isfinite(pairs["true"])
    for lo, hi in zip(GOAL_BINS[:-1], GOAL_BINS[1:]):
        for steps in ("full", "short"):
            g = finite & (pairs["goal_dist"] >= lo) & (pairs["goal_dist"] < hi)
            g &= (pairs["steps"] == 8) if steps == "full" else (pairs["steps"] < 8)
            row = {"goal_m": [lo, hi if np.isfinite(hi) else None], "steps": steps}
            for name, code in CATEGORIES.items():
                m = g & (pairs["cat"] == code)
                row[f"{name}_pairs"] = int(m.sum())
                row[f"{name}_ace"] = [float(err[m, j].mean()) if m.any() else None for j in range(len(models))]
            out["groups"].append(row)
    out["by_speed"] = []
    for i_slow in (True, False):
        for j_slow in (True, False):
            g = finite & ((pairs["speed_i"] < SLOW) == i_slow) & ((pairs["speed_j"] < SLOW) == j_slow)
            g &= np.isfinite(pairs["speed_i"]) & np.isfinite(pairs["speed_j"])
            row = {"affected": "slow" if i_slow else "moving", "neighbour": "slow" if j_slow else "moving"}
            for name, code in CATEGORIES.items():
                m = g & (pairs["cat"] == code)
                row[f"{name}_pairs"] = int(m.sum())
                row[f"{name}_ace"] = [float(err[m, j].mean()) if m.any() else None for j in range(len(models))]
            out["by_speed"].append(row)
    for name, code in CATEGORIES.items():
        m = finite & (pairs["cat"] == code)
        out[f"{name}_ace"] = [float(err[m, j].mean()) for j in range(len(models))]
    n = len(models)
    for j in range(n):
        a = np.concatenate([np.asarray(x["angle"]) for x in agents[j::n]])
        d = np.concatenate([np.asarray(x["goal_dist"]) for x in agents[j::n]])
        out.setdefault("heading_error_deg", []).append(
            {"rule": agents[j]["rule"], "mean": float(a.mean()), "over_14": float((a > 14).mean()),
             "by_goal_m": [float(a[(d >= lo) & (d < hi)].mean()) for lo, hi in zip(GOAL_BINS[:-1], GOAL_BINS[1:])]})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs=2)
    ap.add_argument("--scenario", default="density")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--swap", action="store_true", help="also each head on the other's heading rule")
    ap.add_argument("--no-held-up", action="store_true", help="the crowd without the held-up rule")
    ap.add_argument("--sets", type=Path, nargs="*", default=[], help="scene sets whose walkers' speeds to set beside")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    if args.no_held_up:
        without_held_up_rule()
    pairs, agents = collect(args.models, args.scenario, args.seconds, args.seed, args.swap)
    a, b = args.models
    names = [a, b] + ([f"{a} head, {b} rule", f"{b} head, {a} rule"] if args.swap else [])
    result = {"scenario": args.scenario, "seconds": args.seconds, "seed": args.seed,
              **summarise(names, pairs, agents), "sets": {str(p): set_speeds(p) for p in args.sets}}
    print(json.dumps(result, indent=1))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
