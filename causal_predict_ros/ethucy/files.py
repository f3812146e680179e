"""ETH-UCY scene files: the reader every user of the data shares (training windows, ``bag from-ethucy``).

A file has one row per (frame, pedestrian), ``frame_id<TAB>ped_id<TAB>x<TAB>y`` in metres; frame ids step
by 10, one step being 0.4 s (2.5 Hz), so frame id f is at t = f * 0.04 s. Some files jump between
annotated frame ranges: nothing is known inside a jump, and no window or track piece may span one.
Plain numpy, no ROS.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UsageError

FRAME_ID_STEP = 10                 # between consecutive annotated frames of every file
FRAME_ID_NS = 40_000_000           # one frame id: 0.4 s / 10
MAX_ID = 2**32 - 1                 # the tracks table stores ids as uint32


@dataclass(frozen=True)
class Scene:
    """One file's annotations, frame by frame."""
    frames: np.ndarray                  # (F,) int64 annotated frame ids, increasing
    ids: tuple[np.ndarray, ...]         # per frame: (n,) int64 pedestrian ids, increasing
    positions: tuple[np.ndarray, ...]   # per frame: (n, 2) float64 x, y in metres

    @property
    def times(self) -> np.ndarray:
        """(F,) annotation time of each frame in seconds (frame id * 0.04)."""
        return self.frames * (FRAME_ID_NS * 1e-9)


def read_scene(path) -> Scene:
    """The annotations of one ETH-UCY file. UsageError (one line, naming the file and line) for a missing
    or unreadable file, a row without exactly 4 columns, a value that is not a finite number, a frame or
    pedestrian id that is not a non-negative integer, a pedestrian twice in one frame, or no rows."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise UsageError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise UsageError(f"{path}: cannot read it as text ({getattr(e, 'strerror', None) or e})") from None
    rows, lines = [], []
    for n, line in enumerate(text.splitlines(), 1):
        cols = line.split()             # tabs in the files; any whitespace is accepted
        if not cols:
            continue
        if len(cols) != 4:
            raise UsageError(f"{path}:{n}: expected 4 columns (frame, pedestrian, x, y), got {len(cols)}")
        try:
            values = [float(c) for c in cols]
        except ValueError:
            raise UsageError(f"{path}:{n}: not a number in {line.strip()!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise UsageError(f"{path}:{n}: NaN or infinite value in {line.strip()!r}")
        rows.append(values)
        lines.append(n)
    if not rows:
        raise UsageError(f"{path}: no annotations")
    a = np.array(rows)
    for col, what in ((0, "frame id"), (1, "pedestrian id")):
        bad = np.flatnonzero((a[:, col] != np.round(a[:, col])) | (a[:, col] < 0) | (a[:, col] >= MAX_ID))
        if len(bad):
            raise UsageError(f"{path}:{lines[bad[0]]}: {what} {a[bad[0], col]:g} is not an integer in "
                             f"0..{MAX_ID - 1}")
    frame, ped = a[:, 0].astype(np.int64), a[:, 1].astype(np.int64)
    order = np.lexsort((ped, frame))
    frame, ped, xy = frame[order], ped[order], a[order, 2:]
    twice = np.flatnonzero((np.diff(frame) == 0) & (np.diff(ped) == 0))
    if len(twice):
        raise UsageError(f"{path}:{lines[order[twice[0] + 1]]}: pedestrian {ped[twice[0]]} appears twice in "
                         f"frame {frame[twice[0]]}")
    frames, starts = np.unique(frame, return_index=True)
    return Scene(frames, tuple(np.split(ped, starts[1:])), tuple(np.split(xy, starts[1:])))


def segments(frames) -> list[slice]:
    """Index ranges of ``frames`` (increasing frame ids) that run without a jump (consecutive ids
    FRAME_ID_STEP apart); a window of consecutive frames must lie inside one of them."""
    cuts = np.flatnonzero(np.diff(np.asarray(frames)) != FRAME_ID_STEP) + 1
    bounds = [0, *cuts.tolist(), len(frames)]
    return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:])]


def tracks(scene: Scene):
    """(pedestrian id, frame ids (k,), positions (k, 2)) of each unbroken piece of a track: a pedestrian
    missing from a frame, or a jump of the file, ends the piece (ETH-UCY tracks have no such breaks)."""
    frame = np.repeat(scene.frames, [len(i) for i in scene.ids])
    ped, xy = np.concatenate(scene.ids), np.concatenate(scene.positions)
    order = np.lexsort((frame, ped))
    frame, ped, xy = frame[order], ped[order], xy[order]
    cuts = np.flatnonzero((np.diff(ped) != 0) | (np.diff(frame) != FRAME_ID_STEP)) + 1
    for f, p, x in zip(np.split(frame, cuts), np.split(ped, cuts), np.split(xy, cuts)):
        yield int(p[0]), f, x
