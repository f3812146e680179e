"""Evaluate trained runs on the test sets and write docs/results/*.json, plots and docs/results_table.md.

    .venv/bin/python tools/results.py --runs runs/baseline runs/ranking_s0 ... [--max-scenes 1000]
        [--data-root data] [--table docs/results_table.md] [--plot docs/results/ace_by_quantile.png]

Each run folder's config.json names its method; runs of one method (different seeds) are averaged,
with their standard deviation. Evaluations already written are reused, so the script resumes.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from causal_predict_ros.evaluation.metrics import evaluate
from causal_predict_ros.evaluation.plots import ace_by_quantile, effect_scatter
from causal_predict_ros.files import write_json
from causal_predict_ros.model.predictor import Predictor
from causal_predict_ros.sim.scene_set import load_scenes

DOCS = Path(__file__).resolve().parents[1] / "docs"
TESTS = {"open_area": "open_area_test", "density": "density_test", "narrow_street": "narrow_street_test",
         "open_area_present": "open_area_test_present"}       # folders under --data-root
# A fixed random 500 scenes of each test set (the same for every run) keep the evaluation of 16 runs
# within the CPU budget. Out of distribution, Fig. 5 compares ADE/FDE only: no counterfactuals there.
SCENES = 500
FORECASTS_ONLY = {"density", "narrow_street"}
PAPER_AUTOBOTS = {"ade": 0.255, "fde": 0.497, "ace_nc": 0.045, "ace_dc": 0.595, "ace_ic": 0.616}


def run_label(run: Path) -> tuple[str, str]:
    cfg = json.loads((run / "config.json").read_text())
    removal = json.loads((Path(cfg["train_data"]) / "manifest.json").read_text())["removal"]
    method = cfg["method"]
    if method == "baseline" and cfg.get("init"):
        method = "baseline + fine-tuning (control)"
    if removal != "start":
        method += " (present)"
    return method, f"seed {cfg['seed']}"


def evaluate_run(run: Path, test: str, max_scenes: int | None, threads: int, checkpoint: str = "best.pt",
                 data_root: Path = Path("data")) -> dict:
    tag = "" if checkpoint == "best.pt" else "_" + Path(checkpoint).stem
    out = DOCS / "results" / f"{run.name}{tag}__{test}.json"
    if out.exists():
        return json.loads(out.read_text())
    predictor = Predictor.load(run / checkpoint, threads=threads)
    scenes = load_scenes(data_root / TESTS[test], with_counterfactuals=test not in FORECASTS_ONLY)
    metrics = evaluate(predictor, scenes, max_scenes=max_scenes)
    pairs = metrics.pop("_pairs", None)
    if pairs is not None and test == "open_area":
        np.savez_compressed(run / f"eval{tag}_{test}_pairs.npz", **pairs)
    metrics.update(run=str(run), checkpoint=checkpoint, test=str(data_root / TESTS[test]))
    write_json(out, metrics)
    return metrics


def fmt(values, digits=3):
    values = [v for v in values if v is not None]
    if not values:
        return "-"
    if len(values) == 1:
        return f"{values[0]:.{digits}f}"
    return f"{np.mean(values):.{digits}f} ± {np.std(values):.{digits}f}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", nargs="+", type=Path, required=True)
    ap.add_argument("--tests", nargs="+", default=list(TESTS))
    ap.add_argument("--max-scenes", type=int, default=SCENES)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--no-tables", action="store_true", help="only evaluate (a parallel lane), write no tables")
    ap.add_argument("--checkpoint", default="best.pt",
                    help="file in each run folder to evaluate (e.g. epoch_3.pt); results named after it")
    ap.add_argument("--data-root", type=Path, default=Path("data"), help="folder holding the test sets")
    ap.add_argument("--table", type=Path, default=DOCS / "results_table.md", help="markdown tables to write")
    ap.add_argument("--plot", type=Path, default=DOCS / "results" / "ace_by_quantile.png",
                    help="ACE by quantile plot to write")
    args = ap.parse_args()
    (DOCS / "results").mkdir(exist_ok=True)
    table: dict = {}
    for run in args.runs:
        method, _ = run_label(run)
        for test in args.tests:
            m = evaluate_run(run, test, args.max_scenes, args.threads, args.checkpoint, args.data_root)
            table.setdefault(method, {}).setdefault(test, []).append(m)
            print(f"{run.name:<24} {test:<18} ADE {m['ade']:.3f} FDE {m['fde']:.3f} ACE {m['ace']}", flush=True)
    if args.no_tables:
        return

    lines = ["| method | runs | " + " | ".join(f"{t} ADE / FDE" for t in args.tests) + " |",
             "|---|---|" + "---|" * len(args.tests)]
    for method, tests in table.items():
        cells = [f"{fmt([m['ade'] for m in tests[t]])} / {fmt([m['fde'] for m in tests[t]])}" for t in args.tests]
        lines.append(f"| {method} | {len(tests[args.tests[0]])} | " + " | ".join(cells) + " |")
    # "others only": the ego's own past kept in each counterfactual scene (start labels): what the model
    # reads off the others' changed pasts alone (evaluation/metrics.py).
    lines += ["", "| method | test | ACE | ACE-NC | ACE-DC | ACE-IC | slope direct | slope indirect | "
              "others only: ACE-DC | others only: slope direct |", "|---|---|---|---|---|---|---|---|---|---|"]
    for method, tests in table.items():
        for t in args.tests:
            ms = tests[t]
            others = [m.get("others_only") or {} for m in ms]
            lines.append(f"| {method} | {t} | " + " | ".join(fmt([m.get(k) for m in ms]) for k in
                                                           ("ace", "ace_nc", "ace_dc", "ace_ic", "slope_direct",
                                                            "slope_indirect")) + " | "
                         + " | ".join(fmt([o.get(k) for o in others]) for k in ("ace_dc", "slope_direct")) + " |")
    paper = ", ".join(f"{k.upper()} {v}" for k, v in PAPER_AUTOBOTS.items())
    lines += ["", "Paper, AutoBots baseline (Table 1): " + paper]
    args.table.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))

    if "open_area" in args.tests:
        ace_by_quantile({method: [m["ace_by_quantile"] for m in tests["open_area"]] for method, tests in table.items()},
                        args.plot, "ACE by quantile of the true effect (ID test)")
        drawn = set()
        for run in args.runs:                      # one scatter per method: its first run (seed 0)
            pairs_file = run / "eval_open_area_pairs.npz"
            if pairs_file.exists() and run_label(run)[0] not in drawn:
                drawn.add(run_label(run)[0])
                with np.load(pairs_file) as z:
                    effect_scatter(dict(z), DOCS / "results" / f"effects_{run.name}.png",
                                   f"{run_label(run)[0]} ({run.name}): estimated vs true effect, ID test")


if __name__ == "__main__":
    main()
