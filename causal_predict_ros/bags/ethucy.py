"""ETH-UCY scene files: a reader, and ``causal-predict bag from-ethucy`` (one file as a bag of /crowd/tracks).

A file has one row per (frame, pedestrian), ``frame_id<TAB>ped_id<TAB>x<TAB>y`` in metres; frame ids step
by 10, one step being 0.4 s (2.5 Hz), so frame id f is at t = f * 0.04 s. Some files jump between
annotated frame ranges: nothing is known inside a jump, so nothing is made up there (no message, no
interpolation across it). :func:`read_scene` and :func:`segments` are plain numpy and meant for any user
of the data (training windows must not span a jump either).

In the bag every stamp is the annotation time plus ``bagio.TIME_OFFSET_NS`` (1000 s): the files start at
frame 0, and ROS time 0 means "unset" to a stack run with use_sim_time.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..io import crowd, table
from .bagio import POINTCLOUD2, TIME_OFFSET_NS, TRACKS_TOPIC, cloud_cdr, jazzy, write_bag

FRAME_ID_STEP = 10                 # between consecutive annotated frames of every file
FRAME_ID_NS = 40_000_000           # one frame id: 0.4 s / 10
ANNOTATED_HZ = 2.5
MAX_RATE_HZ = 100.0                # --rate-hz above this only multiplies identical-looking messages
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


def sample_piece(times_ns, positions, grid_ns) -> tuple[np.ndarray, np.ndarray]:
    """Positions (g, 2) and velocities (g, 2, m/s) of a piecewise-linear track at ``grid_ns`` (inside its
    span). The velocity is the slope of the segment arriving at the sample, so at an annotated time it is
    the finite difference to the previous annotation; 0 at the piece's first annotation."""
    t = np.asarray(times_ns, np.float64)
    g = np.asarray(grid_ns, np.float64)
    pos = np.stack([np.interp(g, t, positions[:, 0]), np.interp(g, t, positions[:, 1])], -1)
    slopes = np.diff(positions, axis=0) / (np.diff(t)[:, None] * 1e-9)
    seg = np.searchsorted(t, g, side="left")       # t[seg - 1] < g <= t[seg]
    vel = np.zeros_like(pos)
    vel[seg > 0] = slopes[seg[seg > 0] - 1]
    return pos, vel


def samples(scene: Scene, rate_hz: float | None = None):
    """Every (annotation time ns, id, position, velocity), sorted by time then id: at the annotated frames,
    or with ``rate_hz`` at the multiples of 1/rate_hz inside each piece's own span."""
    out = []
    for pid, frames, xy in tracks(scene):
        t = frames * FRAME_ID_NS
        if rate_hz is None:
            grid = t
        else:
            step = int(round(1e9 / rate_hz))
            grid = np.arange(-(-t[0] // step), t[-1] // step + 1, dtype=np.int64) * step
        pos, vel = sample_piece(t, xy, grid)
        out.append((grid, np.full(len(grid), pid, np.int64), pos, vel))
    t, ids, pos, vel = (np.concatenate(c) for c in zip(*out))
    order = np.lexsort((ids, t))
    return t[order], ids[order], pos[order], vel[order]


def check_rate(rate_hz) -> float | None:
    if rate_hz is None:
        return None
    if not (math.isfinite(rate_hz) and 0 < rate_hz <= MAX_RATE_HZ):
        raise UsageError(f"--rate-hz must be in (0, {MAX_RATE_HZ:g}], not {rate_hz:g}")
    return float(rate_hz)


def run(args) -> int:
    """``bag from-ethucy FILE --out BAG``: one /crowd/tracks message per annotated frame (or per 1/R s
    with --rate-hz R), stamped annotation time + 1000 s, receive time = stamp; exit status 0."""
    rate = check_rate(args.rate_hz)
    scene = read_scene(args.file)
    t, ids, pos, vel = samples(scene, rate)
    if not len(t):
        raise UsageError(f"{args.file}: no track is long enough for a sample at {rate:g} Hz")
    stamps, starts = np.unique(t, return_index=True)
    with write_bag(args.out, args.storage) as writer:
        conn = writer.add_connection(TRACKS_TOPIC, POINTCLOUD2, typestore=jazzy())
        for stamp, i, p, v in zip(stamps, np.split(ids, starts[1:]), np.split(pos, starts[1:]),
                                  np.split(vel, starts[1:])):
            ns = int(stamp) + TIME_OFFSET_NS
            writer.write(conn, ns, cloud_cdr(table.TRACKS, crowd.tracks_columns(i, p, v), ns))
    first, last = (stamps[[0, -1]] + TIME_OFFSET_NS) * 1e-9
    print(f"{args.out}: {len(stamps)} messages on {TRACKS_TOPIC} at {rate or ANNOTATED_HZ:g} Hz, "
          f"{len(np.unique(ids))} pedestrians, stamps {first:.1f} to {last:.1f} s ({last - first:.1f} s; "
          f"annotation time + {TIME_OFFSET_NS * 1e-9:g} s)", file=sys.stderr)
    return 0
