"""Atomic file writes (a reader, or a resumed run, never sees a half-written output) and .npz reading."""
from __future__ import annotations

import json
import os
import shutil
import tempfile
import zipfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np


@contextmanager
def atomic_path(path: Path):
    """Yield a temporary path beside ``path``; it replaces ``path`` only if the block succeeds."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)      # mkstemp's 0600 would make outputs private
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)


@contextmanager
def atomic_folder(path: Path, error: type[Exception]):
    """Yield a temporary folder beside ``path``; it becomes ``path`` only if the block succeeds.
    ``error`` (one line) when ``path`` exists or its folder refuses a new one."""
    path = Path(path)
    if path.exists():
        raise error(f"{path}: already exists")
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    except OSError as e:
        raise error(f"{path}: cannot write here ({e.strerror})") from None
    try:
        yield tmp
        tmp.rename(path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def write_npz(path: Path, arrays: dict, compress: bool = True) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        (np.savez_compressed if compress else np.savez)(f, **arrays)


def write_json(path: Path, obj) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2) + "\n")


def read_npz(path: Path, error: type[Exception], what: str = "a readable .npz archive") -> dict:
    """Every array of the .npz archive at ``path``, pickles refused; ``error`` (the caller's
    CausalPredictError) with a one-line message for a file that is not such an archive."""
    try:
        z = np.load(path, allow_pickle=False)
        arrays = None
        if isinstance(z, np.lib.npyio.NpzFile):
            with z:
                arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:   # how np.load rejects a file
        raise error(f"{path}: not {what} ({e})") from None
    if arrays is None:
        raise error(f"{path}: not {what} (a single array, not an .npz archive)")
    return arrays
