"""The five leave-one-scene-out folds of ETH-UCY: which files, their windows, a fraction of them, and
the folds as dataset folders that ``train`` and ``eval --data`` read.

The folder layout is the benchmark's (``<fold>/{train,val,test}/*.txt``, the held-out scene in the fold's
``test/``). Model selection reads ``val/`` only; ``test/`` is for the final number.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..constants import OBS_FRAMES
from ..errors import DatasetError
from ..evaluation.metrics import constant_velocity, displacement
from ..files import atomic_folder, write_json, write_npz
from . import windows as win
from .files import read_scene

FOLDS = ("eth", "hotel", "univ", "zara1", "zara2")
SPLITS = ("train", "val", "test")
BLOCKS = 8              # a fraction of a file's training windows is whole blocks of its time line
FRACTION_SEED = 0       # the same blocks for every method and training seed


ALL = "all"             # every scene's train (val) slices: for a model meant for any scene, no test


def split_files(root: Path, fold: str, split: str) -> list[Path]:
    """The text files of one split of one fold, sorted; DatasetError when there are none. Fold ``all``:
    the train (or val) slices of all five scenes, each file once (the folds hold identical copies)."""
    if fold not in (*FOLDS, ALL):
        raise DatasetError(f"unknown ETH-UCY fold {fold!r}; choose one of {', '.join((*FOLDS, ALL))}")
    if split not in SPLITS or (fold == ALL and split == "test"):
        raise DatasetError(f"no split {split!r} in fold {fold}; choose one of "
                           f"{', '.join(SPLITS if fold != ALL else SPLITS[:2])}")
    if fold == ALL:
        unique = {f.name: f for k in FOLDS for f in sorted((Path(root) / k / split).glob("*.txt"))}
        files = [unique[name] for name in sorted(unique)]
    else:
        files = sorted((Path(root) / fold / split).glob("*.txt"))
    if not files:
        raise DatasetError(f"{Path(root) / fold / split}: no ETH-UCY files here (expected *.txt; is "
                           f"{root} the benchmark's folder, with eth/ hotel/ univ/ zara1/ zara2/?)")
    return files


def fraction_blocks(n_windows: int, fraction: float, key: str) -> np.ndarray:
    """(n,) bool: the windows of one file kept at ``fraction``: round(fraction * BLOCKS) of its BLOCKS
    consecutive stretches of windows (at least one), chosen by FRACTION_SEED and the file's name. Whole
    stretches, because windows at stride 1 overlap: a random 25% of them would still hold nearly every
    track."""
    if fraction >= 1:
        return np.ones(n_windows, bool)
    keep = max(1, round(fraction * BLOCKS))
    name_seed = int.from_bytes(key.encode(), "little") % 2**32
    chosen = np.random.default_rng([FRACTION_SEED, name_seed]).permutation(BLOCKS)[:keep]
    block = np.arange(n_windows) * BLOCKS // max(n_windows, 1)
    return np.isin(block, chosen)


def split_name(split: str, fraction: float = 1.0) -> str:
    """The folder of a split in ``prepare``'s output: the training windows at a fraction are train_<pct>."""
    return split if split != "train" or fraction >= 1 else f"train_{round(fraction * 100)}"


def split_windows(root: Path, fold: str, split: str, fraction: float = 1.0) -> list[dict]:
    """The protocol's windows of one split (all its files, in file order), at a fraction of training data."""
    if not 0 < fraction <= 1:
        raise DatasetError(f"fraction must be in (0, 1], not {fraction!r}")
    out: list[dict] = []
    for path in split_files(root, fold, split):
        windows = win.protocol(win.scene_windows(read_scene(path)))
        mask = fraction_blocks(len(windows), fraction, path.name)
        out.extend(w for w, m in zip(windows, mask) if m)
    return out


def write_dataset(windows: list[dict], out: Path, source: dict) -> dict:
    """The windows as a dataset folder in ``bag convert``'s layout; written into a temporary folder that
    becomes ``out`` once complete. Returns its stats."""
    from ..bags.convert import pack_shard  # the one windows layout, shared with bag convert
    from ..sim.dataset import SHARD_SIZE, shard_name
    out = Path(out)
    if not windows:
        raise DatasetError(f"{out}: no window to write")
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_folder(out, DatasetError) as tmp:
        for k in range(0, len(windows), SHARD_SIZE):
            write_npz(tmp / shard_name(k // SHARD_SIZE), pack_shard(windows[k:k + SHARD_SIZE]), compress=False)
        tracks = win.scored_tracks(windows)
        stats = {"windows": len(windows), "scenes": len(tracks), "agents": len(tracks),
                 "pedestrians_per_window": float(np.mean([w["present"].sum() for w in windows])), **source}
        write_json(tmp / "manifest.json", {"source": "ethucy", "layout": "windows", "removal": None, **source})
        write_json(tmp / "stats.json", stats)
    return stats


def prepare(root: Path, out: Path, fraction: float = 1.0, folds=FOLDS) -> dict:
    """``out/<fold>/{train,val,test}`` for each fold (train at ``fraction``, as ``train_<pct>``; fold
    ``all`` has no test), skipping those already written (resumable). Returns {folder: stats}."""
    written = {}
    for fold in folds:
        for split in SPLITS if fold != ALL else SPLITS[:2]:
            folder = Path(out) / fold / split_name(split, fraction)
            if (folder / "stats.json").exists():
                continue
            windows = split_windows(root, fold, split, fraction if split == "train" else 1.0)
            written[str(folder)] = write_dataset(windows, folder, {"fold": fold, "split": split,
                                                                   "fraction": fraction if split == "train" else 1.0})
    return written


def baseline_table(root: Path) -> dict:
    """Per held-out scene: test windows, agents in them, and constant- and zero-velocity ADE/FDE under the
    protocol (mean over the scene's scored agents), plus their average over the five scenes."""
    rows: dict[str, dict[str, float]] = {}
    for fold in FOLDS:
        windows = split_windows(root, fold, "test")
        tracks = win.scored_tracks(windows).astype(np.float64)
        past, future = tracks[:, :OBS_FRAMES], tracks[:, OBS_FRAMES:]
        row: dict[str, float] = {"windows": len(windows), "agents": len(tracks)}
        for name, pred in (("cv", constant_velocity(past[:, -1], past[:, -2])),
                           ("zero", np.repeat(past[:, -1:], future.shape[1], 1))):
            ade, fde = displacement(pred, future)
            row[f"{name}_ade"], row[f"{name}_fde"] = float(ade.mean()), float(fde.mean())
        rows[fold] = row
    rows["average"] = {k: float(np.mean([rows[f][k] for f in FOLDS])) for k in
                       ("cv_ade", "cv_fde", "zero_ade", "zero_fde")}
    return rows
