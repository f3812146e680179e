"""Training the prior's learned heading rule (model/heading_net.py) on the simulator's goals.

Every agent observed now in a simulated dataset is a sample: its features (sim/headings.features) and
the direction from its present position to its goal at the present (a follower's goal is its leader's
position then), in its own frame. The loss is one minus the cosine between the net's heading and that
direction. Tracks that begin late (train.loop.late_starts) are mixed in as the forecaster's training
mixes them, since the node sees them all the time.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from ..constants import OBS_FRAMES
from ..errors import DatasetError
from ..model.heading_net import HeadingNet
from ..sim import dataset
from ..sim.headings import features
from .loop import late_starts

LATE_START_PROB = 0.3
BATCH = 512
MIN_GOAL_DISTANCE = 0.1     # m: an agent at its goal has no heading to learn


def samples(path: Path, late_start_prob: float | None = None, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(features (M, F) float32, unit headings (M, 2) float32 in each agent's frame) of a simulated
    dataset's agents; DatasetError for a dataset without the simulator's goals (a converted bag)."""
    raw = dataset.load(Path(path))
    missing = [k for k in ("goals", "leader") if k not in raw]
    if missing:
        raise DatasetError(f"{path}: no simulator goals to learn headings from (no {', '.join(missing)})")
    past = raw["trajectories"][:, :, :OBS_FRAMES].astype(np.float64)
    goal = raw["goals"].astype(np.float64)
    S, N = raw["present"].shape
    follower = raw["leader"] >= 0
    leader = np.where(follower, raw["leader"], 0)
    goal = np.where(follower[..., None], past[np.arange(S)[:, None], leader, -1], goal)
    prob = LATE_START_PROB if late_start_prob is None else late_start_prob
    hidden = late_starts((S, N), prob, np.random.default_rng(seed))
    seen = np.where(hidden[..., None], np.nan, past)
    x, frames, usable = features(seen)
    to_goal = goal - np.nan_to_num(seen[:, :, -1])
    local = np.einsum("bnk,bnak->bna", to_goal, frames)
    length = np.linalg.norm(local, axis=-1)
    keep = usable & raw["present"] & (length > MIN_GOAL_DISTANCE)
    return x[keep], (local[keep] / length[keep][:, None]).astype(np.float32)


def angles(net: HeadingNet, x: torch.Tensor, y: torch.Tensor) -> np.ndarray:
    """Degrees between the net's headings and the true ones."""
    with torch.no_grad():
        cos = (net(x) * y).sum(-1).clamp(-1.0, 1.0)
    return np.degrees(np.arccos(cos.double().numpy()))


def summary(deg: np.ndarray) -> dict:
    return {"mean": float(deg.mean()), **{f"p{q}": float(np.percentile(deg, q)) for q in (50, 75, 90, 99)}}


def fit(train: list[Path], val: Path, epochs: int = 30, lr: float = 1e-3, seed: int = 0,
        progress: bool = True) -> tuple[HeadingNet, dict]:
    """A heading net trained on ``train`` datasets, the epoch with the lowest mean validation angle kept;
    with a report: the validation angles of the displacement rule (the untrained net) and of the net."""
    torch.manual_seed(seed)
    parts = [samples(p, seed=seed + k) for k, p in enumerate(train)]
    x = torch.from_numpy(np.concatenate([p[0] for p in parts]))
    y = torch.from_numpy(np.concatenate([p[1] for p in parts]))
    xv, yv = (torch.from_numpy(a) for a in samples(val, seed=seed + len(train)))
    net = HeadingNet(OBS_FRAMES)
    report: dict[str, Any] = {"train_samples": len(x), "val_samples": len(xv),
                              "displacement": summary(angles(net, xv, yv)), "per_epoch": []}
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, epochs)
    generator = torch.Generator().manual_seed(seed)
    best, best_state = float("inf"), None
    for epoch in tqdm(range(epochs), desc="heading net", unit="epoch", disable=not progress):
        order = torch.randperm(len(x), generator=generator)
        net.train()
        for i in range(0, len(x), BATCH):
            b = order[i:i + BATCH]
            loss = (1.0 - (net(x[b]) * y[b]).sum(-1)).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        sched.step()
        net.eval()
        deg = summary(angles(net, xv, yv))
        report["per_epoch"].append(deg)
        if deg["mean"] < best:
            best, best_state = deg["mean"], {k: v.clone() for k, v in net.state_dict().items()}
            report["best_epoch"], report["learned"] = epoch + 1, deg
    assert best_state is not None
    net.load_state_dict(best_state)
    return net.eval(), report
