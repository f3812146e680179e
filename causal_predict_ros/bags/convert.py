"""``bag convert``: a bag's tracks as a dataset folder that ``train`` and ``eval --data`` read.

Each window is stored once: its agents' 20 grid points (NaN where unobserved) and which agents are
complete (observed at all 20). Loading the dataset (``sim.dataset.load``) makes one scene per (window,
complete agent), that agent in slot 0, the ego the metrics and losses score. A bag that holds the
simulator's ``/crowd/causal_effects_gt`` gives its windows labels: the effects and categories of the
message stamped at the window's last observed point, which are ``present`` removals, so a scene's
counterfactual past is its factual past without the removed agent (``sim.scene_set.PresentRemoval``
makes it when read, never stored). Without ground truth the dataset holds tracks only, which trains
with the prediction loss alone.

The bag is streamed (memory grows with the output, not the bag); shards are written into a temporary
folder that is renamed to the output when everything succeeded.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from .. import stamps
from ..constants import NO_LABEL, OBS_FRAMES
from ..errors import BagError
from ..files import atomic_folder, write_json, write_npz
from ..io.crowd import to_sec
from ..sim.dataset import EMPTY, SHARD_SIZE, shard_name
from . import bagio, decode, formats
from .windows import Window, WindowBuilder


class GroundTruth:
    """The ground-truth effect tables (columns) heard so far, by stamp, for the windows still waiting."""

    def __init__(self) -> None:
        self.by_stamp: dict[int, dict] = {}

    def add(self, stamp: float, columns: dict) -> None:
        self.by_stamp[stamps.ms(stamp)] = columns

    def at(self, stamp: float, tolerance_ms: int = 50) -> dict | None:
        return stamps.nearest(self.by_stamp, stamp, tolerance_ms)

    def forget_before(self, stamp: float) -> None:
        for k in [k for k in self.by_stamp if k < stamps.ms(stamp) - 1000]:
            del self.by_stamp[k]


def window_arrays(window: Window, truth: dict | None) -> dict:
    """A window as stored: its agents in id order, which of them are complete (observed at all 20 grid
    points: each is the ego of one training scene when the dataset is loaded, see ``sim.dataset``) and,
    given the ground truth's table columns (no rows: a window whose ground truth never came), the effect
    matrix among them."""
    traj = window.trajectories
    seen = np.isfinite(traj[..., 0])
    # An agent seen only in the future part is kept for its track, but is no agent of the scene: the
    # model never saw it, so it is neither a prediction target nor a counterfactual removal.
    out = {"trajectories": traj, "present": seen[:, :OBS_FRAMES].any(-1), "complete": seen.all(-1),
           "ids": window.ids, "stamp": np.float64(window.end_of_past)}
    if truth is not None:
        n = len(window.ids)
        effects, category = np.full((n, n), np.nan, np.float32), np.full((n, n), NO_LABEL, np.uint8)
        agent, neighbour = (truth[k].astype(np.int64) for k in ("agent_id", "neighbor_id"))
        a = np.minimum(np.searchsorted(window.ids, agent), n - 1)
        b = np.minimum(np.searchsorted(window.ids, neighbour), n - 1)
        ok = (window.ids[a] == agent) & (window.ids[b] == neighbour) & (a != b)
        effects[a[ok], b[ok]], category[a[ok], b[ok]] = truth["effect"][ok], truth["category"][ok]
        out.update(effects=effects, category=category)
    return out


# How each array of a window marks an empty slot, and how many of its leading axes are agent slots.
# A shard key's slot axes; its empty-slot mark is the datasets' own (sim.dataset.EMPTY, NaN if not listed).
SLOT_AXES = {"stamp": 0, "trajectories": 1, "present": 1, "complete": 1, "ids": 1, "effects": 2, "category": 2}
FILLS = {key: (EMPTY.get(key, np.nan), axes) for key, axes in SLOT_AXES.items()}


def pack_shard(windows: list[dict]) -> dict:
    """Windows of different crowd sizes as one shard's arrays, every window widened to the largest."""
    n = max(len(w["present"]) for w in windows)
    out = {}
    for key, (fill, slot_axes) in FILLS.items():
        if key not in windows[0]:
            continue
        first = np.asarray(windows[0][key])
        a = np.full((len(windows),) + (n,) * slot_axes + first.shape[slot_axes:], fill, first.dtype)
        for row, w in enumerate(windows):
            k = len(w["present"])
            a[(row,) + (slice(0, k),) * slot_axes] = w[key]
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
        gt = [c for c in reader.connections if c.topic == bagio.GROUND_TRUTH_TOPIC and c.msgtype == bagio.POINTCLOUD2]
        bagio.check_types(reader, [track, *gt])
        # Ground truth labels the points of one 0.4 s grid: the windows are laid on that grid.
        phase = next((to_sec(m.header.stamp) for _, _, m in bagio.messages(reader, gt)), None) if gt else None
        total = sum(c.msgcount for c in [track, *gt])
        with atomic_folder(out, BagError) as tmp:
            stats = _convert(bag, track, gt, total, phase, tmp, stride, progress)
            stats.update(bag=str(bag), topic=track.topic, format=track.msgtype)
            write_json(tmp / "manifest.json", {"source": "bag", "bag": str(bag), "topic": track.topic,
                                               "format": track.msgtype, "stride": stride, "layout": "windows",
                                               "removal": "present" if stats["labelled"] else None})
            write_json(tmp / "stats.json", stats)
    return stats


NO_TRUTH = {k: np.zeros(0) for k in ("agent_id", "neighbor_id", "effect", "category")}
LABEL_WAIT = 60.0   # s of tracks a window waits for its ground truth (labelled in a worker, it comes late)


class Writer:
    """Windows into shards, as their ground truth comes: a labelled window waits until the labels stamped
    at its end are in, or LABEL_WAIT seconds of tracks have passed without them."""

    def __init__(self, folder: Path, labelled: bool):
        self.folder, self.labelled, self.truth = folder, labelled, GroundTruth()
        self.waiting: list[Window] = []
        self.pending: list[dict] = []                 # windows of the shard being filled
        self.newest_truth = -np.inf
        self.counts = {"windows": 0, "labelled_windows": 0, "scenes": 0, "shards": 0}
        self.agents: set[int] = set()             # ids of the windows written

    def add_truth(self, truth: decode.Truth) -> None:
        self.truth.add(truth.stamp, truth.columns)
        self.newest_truth = max(self.newest_truth, truth.stamp)

    def release(self, now: float, final: bool = False) -> None:
        waiting = self.waiting
        while waiting and (final or not self.labelled or waiting[0].end_of_past <= self.newest_truth + 0.05
                           or waiting[0].end_of_past < now - LABEL_WAIT):
            window = waiting.pop(0)
            labels = self.truth.at(window.end_of_past)
            # A window whose ground truth is missing is kept, unlabelled (NaN, NO_LABEL).
            arrays = window_arrays(window, (labels or NO_TRUTH) if self.labelled else None)
            egos = int(arrays["complete"].sum())
            if egos:
                self.counts["windows"] += 1
                self.counts["labelled_windows"] += labels is not None
                self.counts["scenes"] += egos
                self.pending.append(arrays)
                self.agents.update(window.ids.tolist())
            self.truth.forget_before(window.end_of_past)
        while len(self.pending) >= SHARD_SIZE or (final and self.pending):
            chunk, self.pending = self.pending[:SHARD_SIZE], self.pending[SHARD_SIZE:]
            # Uncompressed: zlib alone would take several times the bag's read.
            write_npz(self.folder / shard_name(self.counts["shards"]), pack_shard(chunk), compress=False)
            self.counts["shards"] += 1


def _convert(bag: Path, track, gt: list, total: int, phase: float | None, folder: Path, stride: int,
             progress: bool) -> dict:
    from tqdm import tqdm
    builder, writer = WindowBuilder(stride, phase=phase), Writer(folder, labelled=bool(gt))
    malformed = 0
    with decode.DecodedBag(bag, track, gt) as events:
        # After the reading process has started: tqdm's monitor thread would be forked with it.
        bar = tqdm(total=total, desc="bag convert", unit="msg", disable=not progress, file=sys.stderr)
        for k, event in enumerate(events, 1):
            if k % 256 == 0:
                bar.update(256)
            if isinstance(event, decode.Frame):
                windows = builder.add(event.stamp, event.ids, event.positions)
                if windows or writer.waiting:
                    writer.waiting.extend(windows)
                    writer.release(event.stamp)
            elif isinstance(event, decode.Truth):
                writer.add_truth(event)
                writer.release(builder.online.history.newest or -np.inf)
            else:
                malformed += 1
    bar.update(total - bar.n)
    bar.close()
    writer.waiting.extend(builder.finish())          # the bag's last second of windows
    writer.release(np.inf, final=True)
    counts = writer.counts
    if not counts["scenes"]:
        raise BagError(f"topic {track.topic}: no window with an agent tracked for 8 s "
                       f"({builder.accepted} frames accepted, {builder.refused} refused)")
    span = [builder.first, builder.last]
    return {**counts, "malformed_messages": malformed, "agents": len(writer.agents),
            "frames": builder.accepted + builder.refused, "frames_refused": builder.refused, "time_span": span,
            "duration_s": span[1] - span[0], "labelled": counts["labelled_windows"] > 0, "stride": stride}


def run(args) -> int:
    stats = convert(args.bag, args.out, args.topic, args.stride, progress=not args.quiet)
    print(json.dumps({k: stats[k] for k in ("windows", "scenes", "agents", "topic", "format")}), file=sys.stderr)
    return 0

