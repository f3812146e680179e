"""Could a learned head estimate the present-removal effect better than removing the agent? A probe.

For the ego (slot 0) of each scene and each present neighbour j, a small MLP reads features of the
pair and predicts the true effect (L1 loss, which is ACE itself). Feature sets: the frozen encoder's
last-step encodings of the ego and of j (from ``--model``), 10 hand-made pair features (relative
position and velocity in the ego's heading frame, distance, time and distance of closest approach at
constant velocity, both speeds, neighbours), or both. Trained on ``train``, scored on ``test``
against the zero estimator (``causal-predict eval`` of the model on the same test set gives its own
removal estimate's scores). With ``--joint E``, the head on both feature sets is also trained for E
epochs together with the encoder (the effect loss alone: what the architecture can reach, forecasts
not kept).

    .venv/bin/python docs/notebook/probes/effect_head.py --model synthetic_ranking_present \
        --train /tmp/p14/train_present --test /tmp/p14/test_present --out /tmp/p14/effect_head.json [--joint 10]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from causal_predict_ros.constants import DIRECT_CAUSAL, EGO, FRAME_DT, INDIRECT_CAUSAL, NON_CAUSAL, PRED_FRAMES
from causal_predict_ros.evaluation.metrics import separation
from causal_predict_ros.files import write_json
from causal_predict_ros.model.predictor import Predictor
from causal_predict_ros.sim.scene_set import load_scenes
from causal_predict_ros.train.data import to_tensors


def pair_features(past: np.ndarray, present: np.ndarray) -> np.ndarray:
    """(S, N, 10) hand-made features of (ego, j) from the observed pasts (S, N, 8, 2)."""
    p, v = past[:, :, -1], (past[:, :, -1] - past[:, :, -2]) / FRAME_DT
    p, v = np.nan_to_num(p), np.nan_to_num(v)
    heading = v[:, EGO] / np.maximum(np.linalg.norm(v[:, EGO], axis=-1, keepdims=True), 1e-6)
    c, s = heading[:, 0, None], heading[:, 1, None]
    rel_p, rel_v = p - p[:, EGO:EGO + 1], v - v[:, EGO:EGO + 1]
    rot = lambda a: np.stack([c * a[..., 0] + s * a[..., 1], -s * a[..., 0] + c * a[..., 1]], -1)  # noqa: E731
    rp, rv = rot(rel_p), rot(rel_v)
    t_close = np.clip(-(rel_p * rel_v).sum(-1) / np.maximum((rel_v ** 2).sum(-1), 1e-6), 0, PRED_FRAMES * FRAME_DT)
    d_close = np.linalg.norm(rel_p + rel_v * t_close[..., None], axis=-1)
    n = np.broadcast_to(present.sum(1, keepdims=True), present.shape)
    speeds = np.linalg.norm(v, axis=-1)
    return np.concatenate([rp, rv, np.linalg.norm(rel_p, axis=-1)[..., None], t_close[..., None],
                           d_close[..., None], np.broadcast_to(speeds[:, EGO:EGO + 1], speeds.shape)[..., None],
                           speeds[..., None], n[..., None]], -1).astype(np.float32)


def usable(sub) -> tuple[np.ndarray, np.ndarray]:
    """(scene, neighbour) of the pairs scored: present neighbours with a label, both with two last steps."""
    ok = sub.present & np.isfinite(sub.effects[:, EGO]) & np.isfinite(sub.past[:, :, -2:]).all((-1, -2))
    ok[:, EGO] = False
    ok &= np.isfinite(sub.past[:, EGO:EGO + 1, -2:]).all((-1, -2))
    return np.nonzero(ok)


def pairs(model, scenes, chunk: int = 64):
    """Per (scene, neighbour) pair: encodings (2d), hand features (10), true effect, category."""
    enc, hand, true, cat = [], [], [], []
    for i in range(0, len(scenes), chunk):
        sub = scenes.take(np.arange(i, min(i + chunk, len(scenes))))
        with torch.no_grad():
            memory = model.encode(*to_tensors(sub.past))[0][:, 0, :, -1].numpy()      # (B, N, d)
        feats = pair_features(sub.past, sub.present)
        s, j = usable(sub)
        enc.append(np.concatenate([memory[s, EGO], memory[s, j]], -1))
        hand.append(feats[s, j])
        true.append(sub.effects[s, EGO, j])
        cat.append(sub.category[s, EGO, j])
    return np.concatenate(enc), np.concatenate(hand), np.concatenate(true), np.concatenate(cat)


def fit(x: np.ndarray, y: np.ndarray, epochs: int = 60, seed: int = 0):
    torch.manual_seed(seed)
    mean, std = x.mean(0), x.std(0) + 1e-6
    net = torch.nn.Sequential(torch.nn.Linear(x.shape[1], 128), torch.nn.GELU(), torch.nn.Linear(128, 128),
                              torch.nn.GELU(), torch.nn.Linear(128, 1), torch.nn.Softplus())
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    xt, yt = torch.from_numpy((x - mean) / std), torch.from_numpy(y.astype(np.float32))
    rng = np.random.default_rng(seed)
    for _ in range(epochs):
        for b in np.array_split(rng.permutation(len(x)), max(1, len(x) // 256)):
            loss = (net(xt[b])[:, 0] - yt[b]).abs().mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    return lambda z: net(torch.from_numpy((z - mean) / std)).detach().numpy()[:, 0]


def joint(model, train, test, epochs: int, seed: int = 0, chunk: int = 64):
    """The head on both feature sets trained with the encoder (effect loss only); test estimates."""
    torch.manual_seed(seed)
    d = model.cfg.d_model
    hand_all = pair_features(train.past, train.present)
    s, j = usable(train)
    mean, std = hand_all[s, j].mean(0), hand_all[s, j].std(0) + 1e-6
    head = torch.nn.Sequential(torch.nn.Linear(2 * d + 10, 128), torch.nn.GELU(), torch.nn.Linear(128, 128),
                               torch.nn.GELU(), torch.nn.Linear(128, 1), torch.nn.Softplus())
    opt = torch.optim.Adam([{"params": head.parameters(), "lr": 1e-3},
                            {"params": model.parameters(), "lr": 1e-4}])

    def estimate(sub):
        memory = model.encode(*to_tensors(sub.past))[0][:, 0, :, -1]                  # (B, N, d)
        s, j = usable(sub)
        hand = torch.from_numpy((pair_features(sub.past, sub.present)[s, j] - mean) / std)
        return head(torch.cat([memory[s, EGO], memory[s, j], hand], -1))[:, 0], sub.effects[s, EGO, j], \
            sub.category[s, EGO, j]

    rng = np.random.default_rng(seed)
    model.train()
    for _ in range(epochs):
        order = rng.permutation(len(train))
        for i in range(0, len(order), chunk):
            est, true, _ = estimate(train.take(np.sort(order[i:i + chunk])))
            loss = (est - torch.from_numpy(true.astype(np.float32))).abs().mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    model.eval()
    out = [[], [], []]
    with torch.no_grad():
        for i in range(0, len(test), chunk):
            est, true, cat = estimate(test.take(np.arange(i, min(i + chunk, len(test)))))
            for k, a in enumerate((est.numpy(), true, cat)):
                out[k].append(a)
    return [np.concatenate(a) for a in out]


def scores(true, est, cat) -> dict:
    err = np.abs(est - true)
    out = {"ace": float(err.mean())}
    for key, code in (("ace_nc", NON_CAUSAL), ("ace_dc", DIRECT_CAUSAL), ("ace_ic", INDIRECT_CAUSAL)):
        out[key] = float(err[cat == code].mean()) if (cat == code).any() else None
    out["auc"], out["spearman"] = separation(true, est)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--train", type=Path, required=True)
    ap.add_argument("--test", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--joint", type=int, default=0, help="epochs of the head trained with the encoder")
    args = ap.parse_args()
    model = Predictor.load(args.model).model.eval()
    train, test = load_scenes(args.train), load_scenes(args.test)
    train_enc, train_hand, train_true, _ = pairs(model, train)
    test_enc, test_hand, test_true, test_cat = pairs(model, test)
    result = {"train_pairs": len(train_true), "test_pairs": len(test_true),
              "zero": scores(test_true, np.zeros_like(test_true), test_cat)}
    for name, train_x, test_x in (("hand", train_hand, test_hand), ("encoder", train_enc, test_enc),
                                  ("both", np.c_[train_enc, train_hand], np.c_[test_enc, test_hand])):
        result[name] = scores(test_true, fit(train_x, train_true)(test_x), test_cat)
        print(name, result[name], flush=True)
    if args.joint:
        est, true, cat = joint(model, train, test, args.joint)
        result[f"joint_{args.joint}_epochs"] = scores(true, est, cat)
        print("joint", result[f"joint_{args.joint}_epochs"], flush=True)
    write_json(args.out, result)


if __name__ == "__main__":
    main()
