"""Checkpoint files: weights, model config and metadata, loaded without running any code.

A checkpoint is a plain ``torch.save`` of a dict of tensors and JSON-like values, read back with
``torch.load(weights_only=True)``, which refuses anything but tensors and primitive containers.
"""
from __future__ import annotations

import pickle
import zipfile
from pathlib import Path

import torch

from ..errors import ModelLoadError
from ..files import atomic_path
from .autobots import Forecaster, ModelConfig

FORMAT = "causal_predict_ros.forecaster"
FORMAT_VERSION = 1


def save(path: Path, model: Forecaster, metadata: dict | None = None, extra: dict | None = None) -> None:
    """Write a model (and, for training checkpoints, ``extra`` state such as optimiser tensors)."""
    blob = {"format": FORMAT, "format_version": FORMAT_VERSION, "config": model.cfg.to_dict(),
            "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
            "metadata": metadata or {}}
    if extra:
        blob["extra"] = extra
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        torch.save(blob, tmp)


def read(path: Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise ModelLoadError(f"{path}: no such model file")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, zipfile.BadZipFile, EOFError, OSError, ValueError,
            AttributeError, TypeError) as e:
        raise ModelLoadError(f"{path}: not a readable model file ({type(e).__name__}: "
                             f"{str(e).splitlines()[0] if str(e) else ''})") from None
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise ModelLoadError(f"{path}: not a causal_predict_ros model file")
    if blob.get("format_version") != FORMAT_VERSION:
        raise ModelLoadError(f"{path}: model format version {blob.get('format_version')} is not supported "
                             f"(this version reads {FORMAT_VERSION})")
    return blob


def load(path: Path) -> tuple[Forecaster, dict]:
    """The model (in eval mode) and its metadata."""
    blob = read(path)
    # Built from the file's contents alone: a bad value there (ModelConfig's ConfigError, torch's ValueError
    # or TypeError for a layer size, RuntimeError for weights of other shapes) is a bad file, not a bug.
    try:
        model = Forecaster(ModelConfig.from_dict(blob["config"]))
        model.load_state_dict(blob["state_dict"])
    except (KeyError, TypeError, RuntimeError, ValueError) as e:
        raise ModelLoadError(f"{path}: incompatible model ({type(e).__name__}: "
                             f"{str(e).splitlines()[0] if str(e) else ''})") from None
    model.eval()
    return model, blob.get("metadata", {})


def average(paths: list[Path]) -> tuple[Forecaster, dict]:
    """The weight average of models of one network (a "model soup": fine-tunes of one start that differ in
    their batch order average to about their mean score with less of any one run's luck), in eval mode,
    with metadata naming the files (``averaged_from``), keeping each one's own (``members``), and at the top
    only what every member's says alike (its method, its data): no one member's validation score or
    command stands for the average. Every float tensor is the plain mean; any other must agree exactly."""
    if not paths:
        raise ModelLoadError("no model files to average")
    blobs = [read(p) for p in paths]
    for path, blob in zip(paths[1:], blobs[1:]):
        if blob["config"] != blobs[0]["config"]:
            raise ModelLoadError(f"{path}: another network than {paths[0]}'s; only one network's weights average")
    states = [b["state_dict"] for b in blobs]
    mean = {}
    for name, first in states[0].items():
        values = [s[name] for s in states]
        if first.is_floating_point():
            mean[name] = torch.stack(values).mean(dim=0)
        elif all(torch.equal(first, v) for v in values[1:]):
            mean[name] = first
        else:
            raise ModelLoadError(f"{name} differs between the files and is not a float tensor")
    model = Forecaster(ModelConfig.from_dict(blobs[0]["config"]))
    model.load_state_dict(mean)
    model.eval()
    members = [b.get("metadata", {}) for b in blobs]
    shared = {k: v for k, v in members[0].items() if all(k in m and m[k] == v for m in members[1:])}
    return model, {**shared, "averaged_from": [str(p) for p in paths], "members": members}
