"""Does the sim-to-real ranking regulariser act at all? On simulated scenes with start labels that no run
trained on, per model: the share of the ranking pairs (effect gap 0.2-0.5 m) whose embedding distances are
in order (the larger effect, the larger distance), the hinge, and the mean embedding distance, from passes
without dropout. A ranking model that orders more pairs than its baseline learned the regulariser's task.

    .venv/bin/python docs/notebook/probes/ethucy_regulariser.py DATA RUN/best.pt [...] [--scenes 300]
        [--real data/ethucy/eth/train --config configs/ethucy.yaml]

DATA: a `sim generate` dataset with start labels (not the one the runs drew from). With ``--real``, also
the size of the two gradients a training step adds, at the model's weights, averaged over 20 steps' batches:
the real batch's prediction loss and alpha x the simulated batch's regulariser (as train.loop builds them).
"""
from __future__ import annotations

import argparse

import numpy as np
import torch

from causal_predict_ros.constants import EGO
from causal_predict_ros.model import checkpoint
from causal_predict_ros.sim.scene_set import load_scenes
from causal_predict_ros.train import losses
from causal_predict_ros.train.data import counterfactual_batch, pack_counterfactuals, to_tensors


def measure(model, scenes, idx, per_scene: int = 0) -> dict:
    rng = np.random.default_rng(0)
    rows, agents = counterfactual_batch(scenes, idx, per_scene, rng)
    with torch.no_grad():
        anchor = model.embedding(model.encode(*to_tensors(scenes.past[idx]), only=EGO)[0][:, 0, 0])
        past = scenes.cf[idx[rows], agents, :, :8].astype(np.float32)
        cf = torch.cat([model.embedding(model.encode(*to_tensors(past[k:k + 256]), only=EGO)[0][:, 0, 0])
                        for k in range(0, len(rows), 256)])
    packed, eff, valid = pack_counterfactuals(len(idx), rows, cf, scenes.effects[idx[rows], EGO, agents])
    d = losses.cosine_distance(anchor[:, None], packed)
    pairs = losses.ranking_pairs(eff, valid)
    in_order = (d[:, :, None] < d[:, None, :])[pairs]
    return {"pairs": int(pairs.sum()), "in_order": float(in_order.float().mean()),
            "hinge": float(losses.ranking_hinge(d, eff, valid)), "mean_distance": float(d[valid].mean())}


def gradient_sizes(model, cfg, real, sim, steps: int = 20) -> tuple[float, float]:
    from causal_predict_ros.train.loop import TrainingObjective
    objective = TrainingObjective(model, cfg)
    model.train()
    sizes = []
    for k in range(steps):
        rng = np.random.default_rng([1, k])
        idx = rng.choice(len(real), cfg.batch_size, replace=False)
        sim_idx = rng.choice(len(sim), cfg.sim_batch_size, replace=False)
        _, pred, reg, _, _ = objective(real, idx, rng, torch.Generator().manual_seed(k), sim, sim_idx)
        norms = []
        for part in (pred, cfg.regulariser_weight * reg):
            model.zero_grad()
            part.backward(retain_graph=True)
            norms.append(float(torch.sqrt(sum((p.grad ** 2).sum() for p in model.parameters() if p.grad is not None))))
        sizes.append(norms)
    model.eval()
    return tuple(np.mean(sizes, 0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data")
    ap.add_argument("models", nargs="+")
    ap.add_argument("--scenes", type=int, default=300)
    ap.add_argument("--real", help="a real training dataset: also measure the two gradients")
    ap.add_argument("--config", default="configs/ethucy.yaml")
    args = ap.parse_args()
    torch.set_num_threads(1)
    scenes = load_scenes(args.data)
    idx = np.arange(min(args.scenes, len(scenes)))
    for path in args.models:
        model = checkpoint.load(path)[0].eval()
        r = measure(model, scenes, idx)
        print(f"{path}: {r['pairs']} pairs, {100 * r['in_order']:.1f}% in order, hinge {r['hinge']:.5f}, "
              f"mean distance {r['mean_distance']:.4f}")
        if args.real:
            from causal_predict_ros.train import config
            cfg = config.load(args.config, {"method": "ranking", "sim_data": args.data})
            real = load_scenes(args.real, one_per_window=True, max_agents=cfg.max_scene_agents)
            pred, reg = gradient_sizes(model, cfg, real, scenes)
            print(f"    gradient norms: prediction {pred:.2f}, alpha x regulariser {reg:.2f} (ratio {reg / pred:.3f})")


if __name__ == "__main__":
    main()
