"""The shipped effect head with a cheaper rollout prior (sim/prior.py) than it was trained with (10 ORCA
steps a frame, two guesses rolled out, 10 ORCA neighbours).

    .venv/bin/python docs/notebook/probes/prior_steps.py OPEN_AREA_TEST DENSITY_TEST \
        [--settings 10:2:10 5:2:10 ...] [--model synthetic_effect_head] [--out F.json]

For each setting of the prior's rollout: issue 14's scorecard (tools/effect_targets.py's score) on both
present-removal test sets, and the prior's time on ten pasts of the live density crowd (37 agents; one numba
thread, median).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "tools"))

from effect_targets import score  # noqa: E402

from causal_predict_ros.model import predictor as predictor_module  # noqa: E402
from causal_predict_ros.model.predictor import Predictor  # noqa: E402
from causal_predict_ros.sim import prior  # noqa: E402
from causal_predict_ros.sim.live import LiveCrowd  # noqa: E402


def density_histories(n: int = 10) -> list[np.ndarray]:
    """n observed pasts (37, 8, 2) of the live density crowd after its warm-up, one frame apart."""
    live = LiveCrowd("density", 0, warmup=30.0)
    frames = []
    for k in range(4 * (8 + n)):
        live.step()
        if k % 4 == 3:
            pos = np.full((live.present.shape[0], 2), np.nan)
            pos[live.present] = live.crowd.pos[0, live.present]
            frames.append(pos)
    hs = [np.stack(frames[i:i + 8], 1) for i in range(n)]
    return [h[np.isfinite(h[:, -1, 0])] for h in hs]


def median_ms(fn, items) -> float:
    """Median milliseconds of fn over items, after one warm-up call (numba's compile, torch's first pass)."""
    fn(items[0])
    t = []
    for x in items:
        t0 = time.perf_counter()
        fn(x)
        t.append(time.perf_counter() - t0)
    return float(np.median(t) * 1e3)


def prior_ms(histories, **kw) -> float:
    return median_ms(lambda h: prior.prior_effects(h[None], 2, **kw), histories)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("open_area", type=Path)
    ap.add_argument("density", type=Path)
    ap.add_argument("--settings", nargs="+", default=["10:2:10", "5:2:10", "3:2:10"],
                    help="STEPS:ROLLOUTS:NEIGHBOURS each: ORCA steps a frame, guesses rolled out (1: the "
                         "second input copies the first), ORCA's max_neighbors")
    ap.add_argument("--model", default="synthetic_effect_head")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    numba.set_num_threads(1)
    predictor = Predictor.load(args.model, threads=1)
    histories = density_histories()
    rows = []
    for setting in args.settings:
        steps, rollouts, neighbours = (int(x) for x in setting.split(":"))
        kw = dict(steps_per_frame=steps, rollouts=rollouts, max_neighbors=neighbours)
        predictor_module.prior_effects = lambda h, guesses, _steps, kw=kw, **rule: prior.prior_effects(
            h, guesses, **kw, **rule)
        row = {"setting": setting, **kw, "prior_ms_density_37": round(prior_ms(histories, **kw), 1)}
        for name, data in (("open_area", args.open_area), ("density", args.density)):
            m = score(predictor, data)
            row[name] = {k: m[k] for k in ("ade", "ace_nc", "ace_dc", "ace_ic", "auc", "spearman",
                                           "dc_vs_zero", "ic_vs_zero")}
        rows.append(row)
        o, d = row["open_area"], row["density"]
        print(f"{setting}: prior {row['prior_ms_density_37']} ms | open area AUC {o['auc']:.3f} Spearman "
              f"{o['spearman']:.3f} NC {o['ace_nc']:.3f} DC {o['dc_vs_zero']:.2f}x IC {o['ic_vs_zero']:.2f}x "
              f"| density AUC {d['auc']:.3f} NC {d['ace_nc']:.3f} DC {d['dc_vs_zero']:.2f}x", flush=True)
    if args.out:
        args.out.write_text(json.dumps({"model": args.model, "rows": rows}, indent=1, default=float) + "\n")


if __name__ == "__main__":
    main()
