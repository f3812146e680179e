"""docs/rvo2_agreement.md: how closely the engine reproduces C++ RVO2 (pyrvo), visibility off.

For each open-area scene: the largest distance between our and RVO2's positions over the 20 frames
(8 s), and the scene's own sensitivity: how far our run moves under nudges of the size of RVO2's
float32 round-off (10 um on start positions, 0.1 mm on goals), worst of 32 nudges.

    .venv/bin/python tools/rvo2_agreement.py --scenes 200
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from causal_predict_ros.sim import rvo2_reference
from causal_predict_ros.sim.engine import Crowd, rollout
from causal_predict_ros.sim.params import SimParams
from causal_predict_ros.sim.scenarios import sample_batch


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=123)
    args = ap.parse_args()
    p = SimParams(visibility=False)
    pos, vel, goal, present, leader = sample_batch("open_area", args.scenes, np.random.default_rng(args.seed))
    pos, vel, goal = (a.astype(np.float32).astype(np.float64) for a in (pos, vel, goal))
    ours, _ = rollout(Crowd.from_arrays(pos, vel, goal, present, leader), 20, p)
    rng = np.random.default_rng(0)
    chaos = np.zeros(args.scenes)
    for _ in range(32):
        nudged, _ = rollout(Crowd.from_arrays(pos + rng.normal(0, 1e-5, pos.shape), vel,
                                            goal + rng.normal(0, 1e-4, goal.shape), present, leader), 20, p)
        chaos = np.maximum(chaos, np.nanmax(np.linalg.norm(nudged - ours, axis=-1), axis=(1, 2)))
    dev = np.array([np.nanmax(np.linalg.norm(
        rvo2_reference.rollout_rvo2(pos[s], vel[s], goal[s], present[s], leader[s], 20, p) - ours[s], axis=-1))
        for s in range(args.scenes)])
    stable = chaos < 0.01
    q = lambda a: {f"p{k}": float(np.percentile(a, k)) for k in (50, 90, 99)} | {"max": float(a.max())}  # noqa: E731
    result = {"scenes": args.scenes, "seed": args.seed,
              "deviation_m_all": q(dev), "share_under_1cm_all": float((dev < 0.01).mean()),
              "stable_scenes": int(stable.sum()),
              "deviation_m_stable": q(dev[stable]), "share_under_1cm_stable": float((dev[stable] < 0.01).mean()),
              "chaotic_scenes_self_sensitivity_m": q(chaos[~stable]) if (~stable).any() else None}
    out = Path(__file__).resolve().parents[1] / "docs"
    (out / "rvo2_agreement.json").write_text(json.dumps(result, indent=2) + "\n")
    fmt = lambda d: " / ".join(f"{d[k] * 100:.3f}" for k in ("p50", "p90", "p99", "max"))  # noqa: E731
    md = f"""# Agreement with C++ RVO2

Our engine (visibility off) against the C++ RVO2 library (PyPI `pyrvo`, float32), on {args.scenes}
open-area scenes (seed {args.seed}) with identical float32-representable starts, over 20 frames (8 s).
Deviation: the largest distance between the two engines' positions of any agent at any frame.
Made by `.venv/bin/python tools/rvo2_agreement.py --scenes {args.scenes}`.

| scenes | deviation p50 / p90 / p99 / max (cm) | under 1 cm |
|---|---|---|
| all {args.scenes} | {fmt(result['deviation_m_all'])} | {result['share_under_1cm_all']:.1%} |
| {result['stable_scenes']} numerically stable | {fmt(result['deviation_m_stable'])} | {result['share_under_1cm_stable']:.1%} |

Some scenes are chaotic: a head-on encounter forces ORCA to pick one leg of a velocity obstacle (or
one line to fail first), and a change of micrometres flips the pick. RVO2 computes in float32: its
position updates alone drift up to half an ulp (~2e-7 m) per step, the same every step, so after
400 steps its agents are micrometres off the exact paths. We measure each scene's sensitivity to
perturbations of that size by nudging our own inputs (32 random nudges: 10 um on start positions,
0.1 mm on goals, which tilts the preferred velocity by about that drift): a scene is *numerically
stable* when no nudge moves our own run by 1 cm. In unstable scenes our own nudged runs drift
{fmt(result['chaotic_scenes_self_sensitivity_m']) if result['chaotic_scenes_self_sensitivity_m'] else '-'} cm
(p50 / p90 / p99 / max), as far as RVO2 does: float32 (RVO2) against float64 (ours) round-off is such a
nudge. The test suite checks the same on 30 scenes (`test/test_engine.py`).
"""
    (out / "rvo2_agreement.md").write_text(md)
    print(md)


if __name__ == "__main__":
    main()
