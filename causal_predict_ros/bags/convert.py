"""``bag convert``: a bag's tracks as a dataset folder that ``train`` and ``eval --data`` read.

One scene per (window, agent observed at all 20 grid points): that agent in slot 0 (the ego the metrics
and losses score), the window's other agents after it, NaN where unobserved. A bag that holds the
simulator's ``/crowd/causal_effects_gt`` gives its scenes labels: the effects and categories of the
message stamped at the window's last observed point, which are ``present`` removals, and as their
counterfactual pasts the factual past without each agent (all a regulariser reads). Without ground
truth the dataset holds tracks only, which trains with the prediction loss alone.

The bag is streamed (memory grows with the output, not the bag); shards are written into a temporary
folder that is renamed to the output when everything succeeded.
"""
from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from ..constants import DIRECT_CAUSAL, NO_LABEL, OBS_FRAMES
from ..errors import BagError, TableError
from ..files import write_json, write_npz
from ..io import crowd
from ..sim.dataset import SHARD_SIZE, shard_name
from . import bagio, formats
from .windows import Window, WindowBuilder


def stamp_of(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


class GroundTruth:
    """The ground-truth effect tables heard so far, by stamp, for the windows still waiting for them."""

    def __init__(self) -> None:
        self.by_stamp: dict[int, dict] = {}

    def add(self, msg) -> None:
        self.by_stamp[round(stamp_of(msg.header) * 1000)] = crowd.read_effects(msg)

    def at(self, stamp: float, tolerance_ms: int = 50) -> dict | None:
        key = round(stamp * 1000)
        near = [k for k in self.by_stamp if abs(k - key) <= tolerance_ms]
        return self.by_stamp[min(near, key=lambda k: abs(k - key))] if near else None

    def forget_before(self, stamp: float) -> None:
        for k in [k for k in self.by_stamp if k < round(stamp * 1000) - 1000]:
            del self.by_stamp[k]


def scenes_of(window: Window, truth: dict | None) -> list[dict]:
    """One scene per agent observed at every grid point of the window, that agent in slot 0."""
    complete = np.flatnonzero(np.isfinite(window.trajectories).all((-1, -2)))
    if truth is not None:                    # the window's effect matrix, once; each scene reorders it
        n = len(window.ids)
        all_effects, all_category = np.full((n, n), np.nan, np.float32), np.full((n, n), NO_LABEL, np.uint8)
        row = {int(i): r for r, i in enumerate(window.ids)}
        for (a, b), (effect, category) in truth.items():
            if a in row and b in row and a != b:
                all_effects[row[a], row[b]], all_category[row[a], row[b]] = effect, category
    out = []
    for ego in complete:
        order = np.r_[ego, np.delete(np.arange(len(window.ids)), ego)]
        ids, traj = window.ids[order], window.trajectories[order].astype(np.float32)
        # An agent seen only in the future part is kept for its track, but is no agent of the scene: the
        # model never saw it, so it is neither a prediction target nor a counterfactual removal.
        scene = {"trajectories": traj, "present": np.isfinite(traj[:, :OBS_FRAMES]).all(-1).any(-1), "ids": ids,
                 "stamp": np.float64(window.end_of_past)}
        if truth is not None:
            n = len(ids)
            effects, category = all_effects[np.ix_(order, order)], all_category[np.ix_(order, order)]
            cf = np.repeat(traj[None], n, axis=0)                  # [j]: the scene without j, from now on
            cf[np.arange(n), np.arange(n)] = np.nan
            cf[:, :, OBS_FRAMES:] = np.nan                         # their futures were not recorded
            scene.update(effects=effects, category=category, direct=category == DIRECT_CAUSAL, cf_trajectories=cf)
        out.append(scene)
    return out


# How each array of a scene marks an empty slot, and how many of its leading axes are agent slots.
FILLS = {"stamp": (np.nan, 0), "trajectories": (np.nan, 1), "present": (False, 1), "ids": (-1, 1),
         "effects": (np.nan, 2), "category": (NO_LABEL, 2), "direct": (False, 2), "cf_trajectories": (np.nan, 2)}


def pack_shard(scenes: list[dict]) -> dict:
    """Scenes of different crowd sizes as one shard's arrays, every scene widened to the largest."""
    n = max(len(s["present"]) for s in scenes)
    out = {}
    for key, (fill, slot_axes) in FILLS.items():
        if key not in scenes[0]:
            continue
        first = scenes[0][key]
        a = np.full((len(scenes),) + (n,) * slot_axes + first.shape[slot_axes:], fill, first.dtype)
        for row, s in enumerate(scenes):
            k = len(s["present"])
            a[(row,) + (slice(0, k),) * slot_axes] = s[key]
        out[key] = a
    return out


def convert(bag: Path, out: Path, topic: str | None = None, stride: int = 1, progress: bool = True) -> dict:
    """Write the dataset; returns its statistics. BagError for a bag that cannot be converted."""
    out = Path(out)
    if out.exists():
        raise BagError(f"{out}: already exists")
    with bagio.open_bag(bag) as reader:
        track = formats.track_connection(reader.connections, topic)
        if track is None:
            raise BagError(f"{bag}: no track topic" + (f" {topic}" if topic else
                           f" (none of the types {', '.join(formats.READERS)})"))
        if track.msgtype not in formats.READERS:
            raise BagError(f"topic {track.topic}: {track.msgtype} is not a track format")
        gt = [c for c in reader.connections if c.topic == bagio.GROUND_TRUTH_TOPIC]
        bagio.check_types(reader, [track, *gt])
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
        except OSError as e:
            raise BagError(f"{out}: cannot write here ({e.strerror})") from None
        try:
            stats = _convert(reader, track, gt, tmp, stride, progress)
            stats.update(bag=str(bag), topic=track.topic, format=track.msgtype)
            write_json(tmp / "manifest.json", {"source": "bag", "bag": str(bag), "topic": track.topic,
                                               "format": track.msgtype, "stride": stride,
                                               "removal": "present" if stats["labelled"] else None})
            write_json(tmp / "stats.json", stats)
            tmp.rename(out)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return stats


LABEL_WAIT = 60.0   # s of tracks a window waits for its ground truth (labelled in a worker, it comes late)


def _convert(reader, track, gt, folder: Path, stride: int, progress: bool) -> dict:
    from tqdm import tqdm
    # Ground truth labels the points of one 0.4 s grid: the windows are laid on that grid.
    phase = next((stamp_of(m.header) for _, _, m in bagio.messages(reader, gt)), None) if gt else None
    builder, truth = WindowBuilder(stride, phase=phase), GroundTruth()
    pending: list[dict] = []                  # scenes of the shard being filled
    waiting: list = []                        # windows whose ground truth may still come
    counts = {"windows": 0, "labelled_windows": 0, "scenes": 0, "shards": 0, "malformed_messages": 0}
    agents: set[int] = set()
    span = [np.inf, -np.inf]
    newest_truth = -np.inf

    def flush(final: bool = False) -> None:
        while len(pending) >= SHARD_SIZE or (final and pending):
            chunk, pending[:] = pending[:SHARD_SIZE], pending[SHARD_SIZE:]
            write_npz(folder / shard_name(counts["shards"]), pack_shard(chunk))
            counts["shards"] += 1

    def release(now: float, final: bool = False) -> None:
        while waiting and (final or not gt or waiting[0].end_of_past <= newest_truth + 0.05
                           or waiting[0].end_of_past < now - LABEL_WAIT):
            window = waiting.pop(0)
            labels = truth.at(window.end_of_past) if gt else None
            # A window whose ground truth is missing keeps its scenes, unlabelled (NaN, NO_LABEL).
            scenes = scenes_of(window, (labels or {}) if gt else None)
            counts["windows"] += bool(scenes)
            counts["labelled_windows"] += bool(scenes) and labels is not None
            counts["scenes"] += len(scenes)
            pending.extend(scenes)
            truth.forget_before(window.end_of_past)
        flush(final)

    total = sum(c.msgcount for c in [track, *gt])
    bar = tqdm(total=total, desc="bag convert", unit="msg", disable=not progress, file=sys.stderr)
    for conn, _, msg in bagio.messages(reader, [track, *gt]):
        bar.update()
        if conn.topic == bagio.GROUND_TRUTH_TOPIC and conn is not track:
            try:
                truth.add(msg)
                newest_truth = max(newest_truth, stamp_of(msg.header))
            except TableError:
                counts["malformed_messages"] += 1
            release(builder.online.history.newest or -np.inf)
            continue
        try:
            header, ids, pos = formats.read_frame(conn.msgtype, msg)
        except TableError:
            counts["malformed_messages"] += 1
            continue
        stamp = stamp_of(header)
        accepted = builder.accepted
        waiting.extend(builder.add(stamp, ids, pos))
        if builder.accepted > accepted:
            span = [min(span[0], stamp), max(span[1], stamp)]
            agents.update(builder.online.history.newest_ids.tolist())
        release(stamp)
    bar.close()
    release(np.inf, final=True)
    if not counts["scenes"]:
        raise BagError(f"topic {track.topic}: no window with an agent tracked for 8 s "
                       f"({builder.accepted} frames accepted, {builder.refused} refused)")
    return {**counts, "agents": len(agents), "frames": builder.accepted + builder.refused,
            "frames_refused": builder.refused, "time_span": span, "duration_s": span[1] - span[0],
            "labelled": counts["labelled_windows"] > 0, "stride": stride}


def run(args) -> int:
    stats = convert(args.bag, args.out, args.topic, args.stride, progress=not args.quiet)
    print(json.dumps({k: stats[k] for k in ("windows", "scenes", "agents", "topic", "format")}), file=sys.stderr)
    return 0

