"""``causal-predict bag from-ethucy``: one ETH-UCY scene file as a bag of /crowd/tracks.

The file is read by :mod:`causal_predict_ros.ethucy.files`. Nothing is made up inside a jump of the file
(no message, no interpolation across it). In the bag every stamp is the annotation time plus
``bagio.TIME_OFFSET_NS`` (1000 s): the files start at frame 0, and ROS time 0 means "unset" to a stack
run with use_sim_time.
"""
from __future__ import annotations

import math
import sys

import numpy as np

from ..errors import UsageError
from ..ethucy.files import FRAME_ID_NS, Scene, read_scene, tracks
from ..io import crowd, table
from .bagio import POINTCLOUD2, TIME_OFFSET_NS, TRACKS_TOPIC, cloud_cdr, jazzy, write_bag

ANNOTATED_HZ = 2.5
MAX_RATE_HZ = 100.0                # --rate-hz above this only multiplies identical-looking messages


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
