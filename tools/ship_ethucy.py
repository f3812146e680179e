"""Ship ETH-UCY models: per held-out scene the ranking-transfer and baseline runs of `ethucy experiments`
(of the seeds run, the one with the lower validation ADE: the test split never picks), and the model
trained on every scene's training slices, each with a model card.

    .venv/bin/python tools/ship_ethucy.py --runs runs/ethucy [--all runs/ethucy_all] [--out models]

The cards cite the datasets (ETH: Pellegrini et al., ICCV 2009; UCY: Lerner et al., Eurographics 2007),
whose files carry no open-data licence and are for research use.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from causal_predict_ros.ethucy.experiments import METHOD_NAMES
from causal_predict_ros.ethucy.folds import FOLDS
from causal_predict_ros.model import checkpoint

TERMS = """Data: ETH-UCY in the leave-one-scene-out split of Social-GAN (CVPR 2018), as the benchmark folder's
README describes it. ETH (BIWI Walking Pedestrians): S. Pellegrini, A. Ess, K. Schindler, L. van Gool, "You'll never
walk alone: Modeling social behavior for multi-target tracking", ICCV 2009. UCY (Crowds by Example): A. Lerner,
Y. Chrysanthou, D. Lischinski, "Crowds by example", Computer Graphics Forum 2007. The recordings carry no open-data
licence and are distributed for research use; this model was trained on them for research and is shipped on
those terms. Cite both papers wherever results of this model are reported."""


def pick(runs: Path, fold: str, method: str) -> dict:
    """The 100% run of (fold, method) with the lowest validation ADE over its seeds."""
    results = [json.loads(p.read_text()) for p in sorted((runs / fold).glob(f"{method}_100_s*/result.json"))]
    if not results:
        raise SystemExit(f"{runs / fold}: no finished {method} run at 100%")
    best = min(results, key=lambda r: r["val_ade"])
    best["folder"] = str(runs / fold / f"{method}_100_s{best['seed']}")
    best["others"] = [(r["seed"], r["val_ade"], r["test_ade"], r["test_fde"]) for r in results]
    return best


def card(name: str, model, meta: dict, result: dict | None, cfg: dict, fold: str, cv: dict | None,
         code: str | None = None) -> str:
    params = sum(p.numel() for p in model.parameters())
    method = cfg["method"]
    sim = (f"; each step also {cfg['sim_batch_size']} simulated scenes of `{cfg['sim_data']}` (open-area ORCA scenes "
           f"with `start` counterfactual labels) carrying only the ranking regulariser (weight "
           f"{cfg['regulariser_weight']:g}, margin {cfg['margin']:g}, compared without dropout)") if cfg.get("sim_data") else ""
    if fold == "all":
        scope = ("Trained on the training slices of all five scenes (`causal-predict ethucy prepare --folds all`); "
                 "chosen on all five scenes' validation slices. It has no held-out scene: its test numbers would "
                 "count scenes it was trained on, so none are given. For robots among real people.")
        metrics = (f"Validation (all five scenes' val slices, every complete pedestrian): ADE {meta['val_metrics']['ade']:.3f}, "
                   f"FDE {meta['val_metrics']['fde']:.3f} m (epoch {meta['epoch']}).")
    else:
        scope = (f"Trained without the {fold} scene (fold `{fold}`: the other scenes' training slices), chosen on the "
                 f"fold's validation slices only; {fold} itself was used once, for the test number below.")
        seeds = ", ".join(f"seed {s}: val {v:.3f}, test {a:.3f}/{f:.3f}" for s, v, a, f in result["others"])
        cv_text = f"; constant velocity on the same agents {cv['cv_ade']:.3f}/{cv['cv_fde']:.3f}" if cv else ""
        metrics = (f"Held-out scene {fold} (the benchmark protocol: {result['test_agents']} pedestrians, one deterministic "
                   f"forecast each): ADE/FDE {result['test_ade']:.3f}/{result['test_fde']:.3f} m{cv_text}. Shipped seed "
                   f"{result['seed']}, the lower validation ADE of the seeds run ({seeds}). Training took "
                   f"{result['training_s'] / 60:.0f} min ({result['machine']}, code of commit {code or result['commit']}).")
    return f"""# {name}

Forecaster (AutoBots-family, {params} parameters, d_model {model.cfg.d_model}, {model.cfg.encoder_layers} encoder and
{model.cfg.decoder_layers} decoder layers): {METHOD_NAMES[method]}, trained from scratch on real pedestrians{sim}.

- {scope}
- Command: `{meta.get('command')}` (config `configs/ethucy.yaml`: {cfg['epochs']} epochs, cosine learning rate from
  {cfg['lr']:g}, batch {cfg['batch_size']} windows, crowds over {cfg['max_scene_agents']} cut into scenes of an agent and
  its nearest).
- Data preparation: `causal-predict ethucy prepare --out data/ethucy{' --folds all' if fold == 'all' else ''}` (the benchmark's text files{'' if not cfg.get('sim_data') else '; the simulated scenes: `causal-predict sim generate --scenario open_area --scenes 4000 --seed 0 --out data/sim_open_area_start`'}).
- Effects: the paper's removal estimator (forecast with and without each agent's history).
- {metrics}

{TERMS}
"""


def ship(run_folder: Path, target: Path, result: dict | None, fold: str, cv: dict | None,
         code: str | None = None) -> None:
    model, meta = checkpoint.load(run_folder / "best.pt")
    cfg = meta["config"]
    meta = dict(meta, shipped_from=str(run_folder), effect_estimator="removal", data_terms=TERMS)
    if result is not None:
        meta["test_metrics"] = {fold: {"ade": result["test_ade"], "fde": result["test_fde"],
                                       "agents": result["test_agents"]}}
    checkpoint.save(target.with_suffix(".pt"), model, meta)
    target.with_suffix(".md").write_text(card(target.stem, model, meta, result, cfg, fold, cv, code))
    print(f"{target.with_suffix('.pt')}: from {run_folder}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, required=True, help="the folder `ethucy experiments` wrote")
    ap.add_argument("--all", type=Path, help="the run folder of the model trained on every scene")
    ap.add_argument("--out", type=Path, default=Path("models"))
    ap.add_argument("--code-commit", help="the commit whose code the runs ran, where result.json's is a working tree's "
                                          "parent (runs started before their code was committed)")
    ap.add_argument("--baselines", type=Path, default=Path("docs/results/ethucy_baselines.json"),
                    help="`causal-predict ethucy baselines --json` output (constant velocity on the cards)")
    args = ap.parse_args()
    cv = json.loads(args.baselines.read_text()) if args.baselines.exists() else {}
    for fold in FOLDS:
        for method in ("ranking", "baseline"):
            result = pick(args.runs, fold, method)
            ship(Path(result["folder"]), args.out / f"ethucy_{fold}_{method}", result, fold, cv.get(fold),
                 args.code_commit)
    if args.all:
        ship(args.all, args.out / "ethucy_all_ranking", None, "all", None)


if __name__ == "__main__":
    main()
