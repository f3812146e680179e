"""Copy a run's best model into models/ with a model card (data, command, metrics).

    .venv/bin/python tools/ship_model.py runs/ranking models/synthetic_ranking [--targets docs/results/F.json]

The card's metrics are read from the run's evaluations in docs/results/ (tools/results.py); with
``--targets``, also the effect estimators' scorecard of tools/effect_targets.py for this model.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from causal_predict_ros.model import checkpoint

DOCS = Path(__file__).resolve().parents[1] / "docs"
NODE_PRIOR = (" (the node runs the head on nearly every frame with a rollout prior computed beside it, some frames old: "
              "docs/interfaces.md, `predictor_node`)")


def estimator_lines(model, targets: Path | None, shipped_as: str, run_file: Path) -> tuple[str, str, dict]:
    """The card's lines on how the model estimates effects, its scorecard table, and that scorecard (the
    record's entries for the model under its shipped name or as the run's file)."""
    if model.cfg.effect_head:
        prior = (f", reading {model.cfg.effect_prior} rollout guess{'es' if model.cfg.effect_prior > 1 else ''} of "
                 f"the crowd model (`sim/prior.py`) rolled out at {model.cfg.effect_prior_steps} ORCA steps a frame, "
                 f"each agent heading by the `{model.cfg.effect_prior_heading}` rule (`sim/headings.py`)"
                 if model.cfg.effect_prior else "")
        how = (f"- Effects: its learned effect head (width {model.cfg.effect_head}{prior}), trained against the "
               f"simulator's present-removal labels; `Predictor.predict` and the predictor node use it unless told "
               f"otherwise{NODE_PRIOR if model.cfg.effect_prior else ''}. The paper's removal estimator stays available (`estimator=\"removal\"`, node parameter "
               f"`effect_estimator: removal`). What each estimates: docs/interfaces.md, \"Effect estimators\".")
    else:
        how = ("- Effects: the paper's removal estimator (forecast with and without each agent's history; "
               "docs/interfaces.md, \"Effect estimators\").")
    if targets is None:
        return how, "", {}
    record = json.loads(targets.read_text())
    rows, kept = [], {}
    for spec, entry in record["models"].items():
        name = spec.split(":")[0]
        if Path(name).stem != shipped_as and name != shipped_as and Path(name).resolve() != run_file.resolve():
            continue
        if entry["estimator"] in kept:
            raise SystemExit(f"{targets} scores the {entry['estimator']} estimator of {shipped_as} twice "
                             f"({spec} and another): which one is the shipped model's is ambiguous")
        kept[entry["estimator"]] = entry
        for test in ("open_area", "density"):
            if entry.get(test):
                m = entry[test]
                rows.append(f"| {test} | {entry['estimator']} | {m['auc']:.3f} | {m['spearman']:.3f} | "
                            f"{m['ace_nc']:.3f} | {m['dc_vs_zero']:.2f}x | {m['ic_vs_zero']:.2f}x |")
    table = ("\nEffects on present-removal test sets (`tools/effect_targets.py`, " + f"`{targets}`: "
             f"{record['open_area']}, {record['density']}; the ego's neighbours; ACE over the zero estimator's on the "
             "same pairs):\n\n| test set | estimator | AUC | Spearman | ACE-NC | ACE-DC / zero's | ACE-IC / zero's |\n"
             "|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n")
    return how, table, kept


def main(run: Path, target: Path, targets: Path | None = None) -> None:
    model, meta = checkpoint.load(run / "best.pt")
    cfg = json.loads((run / "config.json").read_text())
    evals = {p.name.split("__", 1)[1][:-5]: json.loads(p.read_text())
             for p in sorted((DOCS / "results").glob(f"{run.name}__*.json"))}
    meta = dict(meta, shipped_from=str(run), test_metrics={k: {m: v.get(m) for m in
                                                               ("ade", "fde", "ace", "ace_nc", "ace_dc", "ace_ic",
                                                                "auc", "spearman")}
                                                           for k, v in evals.items()})
    how, effects_table, scorecard = estimator_lines(model, targets, target.stem, run / "best.pt")
    meta["effect_estimator"] = "head" if model.cfg.effect_head else "removal"
    if scorecard:
        meta["effect_targets"] = scorecard
    init_meta = checkpoint.read(Path(cfg["init"]))["metadata"] if cfg.get("init") and Path(cfg["init"]).is_file() else {}
    if model.cfg.effect_prior_heading == "learned" and "heading_net" in init_meta:
        meta["heading_net"] = init_meta["heading_net"]      # how tools/fit_heading_net.py fitted it
    checkpoint.save(target.with_suffix(".pt"), model, meta)
    rows = "\n".join(f"| {k} | {v['ade']:.3f} | {v['fde']:.3f} | " +
                     " | ".join("-" if v.get(m) is None else f"{v[m]:.3f}"
                                for m in ("ace", "ace_nc", "ace_dc", "ace_ic", "auc", "spearman"))
                     + " |" for k, v in evals.items())
    params = sum(p.numel() for p in model.parameters())
    init = f"`{cfg['init']}`" if cfg.get('init') else 'scratch'
    if 'derived_from' in init_meta:   # tools/drop_decoder_layers.py wrote it
        init += (f": `{init_meta['derived_from']}` cut to {init_meta['decoder_layers_kept']} decoder layer(s) "
                 f"(`tools/drop_decoder_layers.py {init_meta['derived_from']} "
                 f"--keep {init_meta['decoder_layers_kept']} --out {cfg['init']}`; that model's own command is in "
                 f"its metadata, `{init_meta.get('command', '?')}`)")
    card = f"""# {target.stem}

Forecaster (AutoBots-family, {params} parameters, d_model {model.cfg.d_model}, {model.cfg.encoder_layers} encoder and
{model.cfg.decoder_layers} decoder layer{'s' if model.cfg.decoder_layers > 1 else ''}) trained with the `{cfg['method']}` method.

- Training data: `{cfg['train_data']}` (simulated open-area scenes, `causal-predict sim generate`;
  {'first ' + str(cfg['max_train_scenes']) + ' scenes, ' if cfg.get('max_train_scenes') else ''}{cfg['epochs']} epochs), validation `{cfg['val_data']}`
  (model chosen on validation {cfg['select_on'].upper()}: epoch {meta.get('epoch')}).
- Initialised from: {init}.
- Command: `{meta.get('command', 'causal-predict train --config ... --out ' + str(run))}`
{how}
- Config: see `config` in the checkpoint's metadata (`checkpoint.read(path)['metadata']`).

Test metrics (ego of each scene; metres; `tools/results.py`, `causal-predict eval`; every test set:
the same fixed random 500 of its 2000 scenes for every model; density and narrow street: forecasts only):

| test set | ADE | FDE | ACE | ACE-NC | ACE-DC | ACE-IC | AUC | Spearman |
|---|---|---|---|---|---|---|---|---|
{rows}
{effects_table}
Limits: trained on simulated ORCA crowds only; it has not seen real pedestrians (for real people: the
ETH-UCY models, docs/ethucy.md). Forecasts are deterministic (one mode).
"""
    target.with_suffix(".md").write_text(card)
    print(card)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="training run folder (its best.pt is shipped)")
    ap.add_argument("target", type=Path, help="models/<name> (without suffix): .pt and .md are written")
    ap.add_argument("--targets", type=Path, help="tools/effect_targets.py's JSON naming the shipped model")
    args = ap.parse_args()
    main(args.run, args.target, args.targets)
