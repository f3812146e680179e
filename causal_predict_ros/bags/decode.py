"""A bag's track frames and ground-truth tables, read and decoded in a second process.

Reading and deserialising a tracks message costs about as much as everything ``bag convert`` then does
with it, so the two run side by side: a child process reads the bag, decodes each tracks message with
its format's reader (bags/formats.py) and each ground-truth table (io/table.py), and sends them in
batches, in the bag's order; the caller runs the predictor node's history code on them as they come.
The pipe blocks the child while the caller is a batch behind, so memory stays flat whatever the bag's
length. Errors reading the bag come back as the BagError they were in the child.
"""
from __future__ import annotations

import multiprocessing as mp
import signal
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import BagError, TableError
from ..io import table
from . import bagio, formats

BATCH = 32                  # messages a batch: about one pipe buffer of a 40-agent crowd


@dataclass
class Frame:
    stamp: float
    ids: np.ndarray | None   # None: anonymous detections (PoseArray)
    positions: np.ndarray    # (n, 2)


@dataclass
class Truth:
    stamp: float
    columns: dict            # the effects table (io/table.py EFFECTS)


MALFORMED = "malformed"      # a message that did not decode, counted and skipped


def stamp_of(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def decoded(bag: Path, track_topic: str, truth_topics: list[str]) -> Iterator[Frame | Truth | str]:
    """Every message of ``track_topic`` as a Frame and of ``truth_topics`` as a Truth, in receive
    order; MALFORMED for one that does not decode. BagError for a bag that cannot be read."""
    # fork where there is one: the child needs nothing of the parent but its arguments, and starts at once.
    context = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    receive, send = context.Pipe(duplex=False)
    child = context.Process(target=_read, args=(send, Path(bag), track_topic, truth_topics),  # type: ignore[attr-defined]
                            daemon=True)
    child.start()
    send.close()
    try:
        while True:
            try:
                batch = receive.recv()
            except EOFError:
                raise BagError(f"{bag}: the reading process ended without a word (exit code "
                               f"{child.join(5) or child.exitcode})") from None
            if batch is None:
                return
            if isinstance(batch, BagError):
                raise batch
            yield from _unpack(*batch)
    finally:
        receive.close()
        if child.is_alive():
            child.terminate()
        child.join(5)


def _read(send, bag: Path, track_topic: str, truth_topics: list[str]) -> None:
    # Ctrl-C reaches the whole process group: the caller stops this process once it has cleaned up.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        with bagio.open_bag(bag) as reader:
            connections = [c for c in reader.connections if c.topic in (track_topic, *truth_topics)]
            events: list = []
            for conn, _, msg in bagio.messages(reader, connections):
                events.append(_decode(conn, msg, conn.topic == track_topic))
                if len(events) == BATCH:
                    send.send(_pack(events))
                    events = []
            if events:
                send.send(_pack(events))
        send.send(None)
    except BagError as e:
        send.send(e)
    except Exception as e:      # anything else in reading is also the bag's fault as far as the caller goes
        send.send(BagError(f"{bag}: cannot read the bag's messages ({type(e).__name__}: {e})"))
    finally:
        send.close()


def _decode(conn, msg, is_track: bool):
    try:
        if is_track:
            header, ids, positions = formats.read_frame(conn.msgtype, msg)
            return Frame(stamp_of(header), ids, positions)
        return Truth(stamp_of(msg.header), table.unpack(msg, table.EFFECTS))
    except TableError:
        return MALFORMED


def _pack(events: list) -> tuple:
    """A batch as few arrays as possible (pickling many small arrays costs more than the reading)."""
    frames = [e for e in events if isinstance(e, Frame)]
    kinds = ["f" if isinstance(e, Frame) else e for e in events]
    sizes = np.array([len(f.positions) for f in frames], np.int64)
    anonymous = np.array([f.ids is None for f in frames], bool)
    ids = np.concatenate([f.ids for f in frames if f.ids is not None] or [np.zeros(0, np.int64)])
    positions = np.concatenate([f.positions for f in frames] or [np.zeros((0, 2))])
    stamps = np.array([f.stamp for f in frames], np.float64)
    return kinds, stamps, sizes, anonymous, ids, positions


def _unpack(kinds, stamps, sizes, anonymous, ids, positions) -> Iterator[Frame | Truth | str]:
    ends = np.cumsum(sizes)
    id_ends = np.cumsum(np.where(anonymous, 0, sizes))
    frame = 0
    for kind in kinds:
        if kind != "f":
            yield kind
            continue
        end, id_end = int(ends[frame]), int(id_ends[frame])
        start = end - int(sizes[frame])
        yield Frame(float(stamps[frame]), None if anonymous[frame] else ids[id_end - int(sizes[frame]):id_end],
                    positions[start:end])
        frame += 1
