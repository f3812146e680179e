"""The sim-to-real study on ETH-UCY: one run per (fold, method, fraction, seed), and its table.

A run trains on the fold's training windows (at a fraction), picks its checkpoint on the fold's ``val/``
(``best.pt``, by validation ADE), and only then scores that checkpoint once on ``test/``, the held-out
scene. ``RUN/result.json`` marks a finished run; anything less is resumed (``train --resume``).
"""
from __future__ import annotations

import csv
import json
import platform
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DatasetError
from ..files import write_json
from .folds import FOLDS, split_name

METHOD_NAMES = {"baseline": "Baseline: real data only", "vanilla": "+ Vanilla: simulated scenes' prediction loss",
                "augment": "+ Augment: and their non-causal removals", "contrastive": "+ Contrast (sim-to-real)",
                "ranking": "+ Ranking (sim-to-real)"}
PAPER_NAMES = {"baseline": "AutoBots", "vanilla": "+ Vanilla", "augment": "+ Augment", "contrastive": "+ Contrast",
               "ranking": "+ Ranking"}
METHOD_ORDER = tuple(METHOD_NAMES)

# The paper's appendix tables (ADE/FDE, metres; AutoBots and its sim-to-real variants), per fraction.
PAPER = {
    0.25: {"baseline": [(0.942, 1.886), (0.333, 0.662), (0.563, 1.156), (0.446, 0.958), (0.409, 0.904)],
           "vanilla": [(0.956, 1.893), (0.352, 0.698), (0.537, 1.143), (0.439, 0.969), (0.426, 0.935)],
           "augment": [(0.942, 1.867), (0.359, 0.722), (0.544, 1.152), (0.441, 0.971), (0.409, 0.922)],
           "contrastive": [(0.938, 1.885), (0.320, 0.616), (0.565, 1.187), (0.450, 0.971), (0.386, 0.821)],
           "ranking": [(0.906, 1.814), (0.307, 0.582), (0.556, 1.157), (0.435, 0.942), (0.376, 0.819)]},
    0.5: {"baseline": [(0.940, 1.883), (0.326, 0.612), (0.566, 1.197), (0.434, 0.945), (0.358, 0.787)],
          "vanilla": [(0.923, 1.913), (0.342, 0.661), (0.535, 1.141), (0.430, 0.954), (0.383, 0.886)],
          "augment": [(0.937, 1.885), (0.340, 0.660), (0.535, 1.146), (0.424, 0.938), (0.377, 0.878)],
          "contrastive": [(0.935, 1.870), (0.344, 0.667), (0.554, 1.148), (0.422, 0.913), (0.346, 0.772)],
          "ranking": [(0.903, 1.810), (0.300, 0.566), (0.543, 1.146), (0.420, 0.911), (0.331, 0.725)]},
    1.0: {"baseline": [(0.938, 1.916), (0.334, 0.678), (0.550, 1.152), (0.420, 0.916), (0.343, 0.787)],
          "vanilla": [(0.923, 1.913), (0.331, 0.638), (0.527, 1.133), (0.410, 0.907), (0.346, 0.783)],
          "augment": [(0.938, 1.878), (0.332, 0.635), (0.518, 1.141), (0.403, 0.890), (0.348, 0.796)],
          "contrastive": [(0.930, 1.896), (0.321, 0.605), (0.538, 1.154), (0.412, 0.899), (0.345, 0.791)],
          "ranking": [(0.900, 1.780), (0.296, 0.556), (0.539, 1.148), (0.408, 0.889), (0.325, 0.715)]},
}


@dataclass(frozen=True)
class Grid:
    folds: tuple = FOLDS
    methods: tuple = ("baseline", "ranking")
    fractions: tuple = (1.0,)
    seeds: tuple = (0,)

    def runs(self):
        """(fold, method, fraction, seed), the cheapest first within a seed: every seed's full table
        fills before the next seed starts."""
        for seed in self.seeds:
            for fraction in self.fractions:
                for method in self.methods:
                    for fold in self.folds:
                        yield fold, method, fraction, seed


def train_folder(data: Path, fold: str, fraction: float) -> Path:
    return Path(data) / fold / split_name("train", fraction)


def run_name(fold: str, method: str, fraction: float, seed: int) -> str:
    return f"{fold}/{method}_{round(fraction * 100)}_s{seed}"


def _commit() -> str | None:
    try:
        return subprocess.run(["git", "describe", "--always", "--dirty"], capture_output=True, text=True,
                              check=True, cwd=Path(__file__).resolve().parent).stdout.strip() or None
    except (OSError, subprocess.CalledProcessError):
        return None


def run_one(data: Path, sim_data: Path | None, out: Path, config: Path, overrides: dict, fold: str, method: str,
            fraction: float, seed: int, progress: bool = True) -> dict:
    """Train (or resume) one run, test its validation-selected checkpoint, write RUN/result.json."""
    from ..evaluation.metrics import all_agent_scores
    from ..model.predictor import Predictor
    from ..sim.scene_set import load_scenes
    from ..train import config as train_config
    from ..train.loop import run as train
    folder = Path(out) / run_name(fold, method, fraction, seed)
    train_data, val_data, test_data = train_folder(data, fold, fraction), Path(data) / fold / "val", \
        Path(data) / fold / "test"
    for path in (train_data, val_data, test_data):
        if not (path / "stats.json").exists():
            raise DatasetError(f"{path}: no dataset (run `causal-predict ethucy prepare --out {data}"
                               f"{'' if fraction >= 1 else f' --fractions {fraction:g}'}`)")
    if method != "baseline" and sim_data is None:
        raise DatasetError(f"method {method} is sim-to-real: give --sim-data (a simulated, labelled dataset)")
    settings = {**overrides, "method": method, "seed": seed, "train_data": str(train_data),
                "val_data": str(val_data), "sim_data": None if method == "baseline" else str(sim_data)}
    cfg = train_config.load(config, settings)
    start = time.time()
    train(cfg, folder, resume=(folder / "last.pt").exists(), progress=progress)
    train_s = _training_seconds(folder / "metrics.csv")
    t0 = time.time()
    predictor = Predictor.load(folder / "best.pt", threads=cfg.threads)
    test = all_agent_scores(predictor, load_scenes(test_data, with_counterfactuals=False, one_per_window=True))
    best = json.loads((folder / "best.json").read_text())
    val = predictor.metadata.get("val_metrics", {})
    result = {"fold": fold, "method": method, "fraction": fraction, "seed": seed,
              "test_ade": test["ade"], "test_fde": test["fde"], "test_agents": test["agents"],
              "val_ade": val.get("ade"), "val_fde": val.get("fde"), "best_epoch": best.get("epoch"),
              "epochs": cfg.epochs, "training_s": train_s, "test_s": round(time.time() - t0, 1),
              "wall_s_this_call": round(time.time() - start, 1), "config": cfg.to_dict(),
              "machine": f"{platform.processor() or platform.machine()}, {cfg.threads} torch thread(s)",
              "commit": _commit()}
    write_json(folder / "result.json", result)
    return result


def _training_seconds(metrics_csv: Path) -> float:
    """The training time of every epoch the run's log holds (validation excluded), summed."""
    with open(metrics_csv, newline="") as f:
        return round(sum(float(row["epoch_s"]) for row in csv.DictReader(f)), 1)


def run_grid(grid: Grid, data: Path, sim_data: Path | None, out: Path, config: Path, overrides: dict,
             progress: bool = True) -> list[dict]:
    from tqdm import tqdm
    todo = [r for r in grid.runs() if not (Path(out) / run_name(*r) / "result.json").exists()]
    results = []
    for fold, method, fraction, seed in tqdm(todo, desc="ethucy runs", unit="run", disable=not progress):
        results.append(run_one(data, sim_data, out, config, overrides, fold, method, fraction, seed, progress))
        r = results[-1]
        print(f"{run_name(fold, method, fraction, seed)}: test ADE {r['test_ade']:.3f} FDE {r['test_fde']:.3f} "
              f"(val ADE {r['val_ade']:.3f}, epoch {r['best_epoch']}, {r['training_s']:.0f} s)", flush=True)
    return results


def summarise(runs: Path) -> dict:
    """{fraction: {method: {fold: {ade, fde, ade_std, fde_std, seeds}, "average": ...}}} over the runs'
    result.json files; the average over folds only where every fold has the same seeds."""
    results = [json.loads(p.read_text()) for p in sorted(Path(runs).glob("*/*/result.json"))]
    if not results:
        raise DatasetError(f"{runs}: no finished run (no */*/result.json)")
    out: dict = {}
    for r in results:
        cell = out.setdefault(str(r["fraction"]), {}).setdefault(r["method"], {}).setdefault(r["fold"], {})
        cell.setdefault("by_seed", {})[str(r["seed"])] = (r["test_ade"], r["test_fde"], r["training_s"])
    for methods in out.values():
        for folds in methods.values():
            for cell in folds.values():
                values = np.array(list(cell["by_seed"].values()))
                cell.update(ade=float(values[:, 0].mean()), fde=float(values[:, 1].mean()),
                            ade_std=float(values[:, 0].std()), fde_std=float(values[:, 1].std()),
                            training_s=float(values[:, 2].mean()), seeds=sorted(cell["by_seed"], key=int))
            seeds = [set(folds[f]["seeds"]) for f in FOLDS if f in folds]
            if len(seeds) == len(FOLDS) and all(s == seeds[0] for s in seeds):
                per_seed = np.array([[np.mean([folds[f]["by_seed"][s][k] for f in FOLDS]) for k in (0, 1)]
                                     for s in sorted(seeds[0], key=int)])
                folds["average"] = {"ade": float(per_seed[:, 0].mean()), "fde": float(per_seed[:, 1].mean()),
                                    "ade_std": float(per_seed[:, 0].std()), "fde_std": float(per_seed[:, 1].std()),
                                    "seeds": sorted(seeds[0], key=int)}
    return out


def _cell(c: dict | None) -> str:
    if c is None:
        return "-"
    spread = f" ±{c['ade_std']:.3f}/{c['fde_std']:.3f}" if len(c["seeds"]) > 1 else ""
    return f"{c['ade']:.3f}/{c['fde']:.3f}{spread}"


def markdown(summary: dict, cv: dict | None) -> str:
    """One table per fraction: the project's methods (mean ± std over seeds), constant velocity, and the
    paper's rows for reference."""
    cols = [*FOLDS, "average"]
    head = "| {} | " + " | ".join(c.upper() if c != "average" else "AVG" for c in cols) + " |\n"
    rule = "|---" * (len(cols) + 1) + "|\n"
    text = []
    for fraction in sorted(summary, key=float):
        methods = summary[fraction]
        lines = [head.format(f"{round(float(fraction) * 100)}% of the real training data"), rule]
        for m in METHOD_ORDER:
            if m in methods:
                seeds = max(len(c["seeds"]) for c in methods[m].values())
                lines.append(f"| {METHOD_NAMES[m]}, {seeds} seed{'s' if seeds > 1 else ''} | "
                             + " | ".join(_cell(methods[m].get(c)) for c in cols) + " |\n")
        if cv is not None:
            lines.append("| constant velocity | " + " | ".join(
                f"{cv[c]['cv_ade']:.3f}/{cv[c]['cv_fde']:.3f}" for c in cols) + " |\n")
        for m, rows in PAPER.get(float(fraction), {}).items():
            avg = np.mean(rows, 0)
            lines.append(f"| paper: {PAPER_NAMES[m]} | " + " | ".join(f"{a:.3f}/{f:.3f}" for a, f in rows)
                         + f" | {avg[0]:.3f}/{avg[1]:.3f} |\n")
        text.append("".join(lines))
    return "\n".join(text)
