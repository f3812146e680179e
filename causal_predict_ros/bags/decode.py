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
import traceback
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import BagError, TableError
from ..io import table
from ..io.crowd import to_sec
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


class DecodedBag:
    """``with DecodedBag(bag, track, truths) as events: for event in events: ...``: every message of the
    connection ``track`` as a Frame and of the connections ``truths`` as a Truth, in receive order;
    MALFORMED for one that does not decode. The reading process runs from ``with`` to the end of the
    block. BagError for a bag that cannot be read; a bug in the reading process is a RuntimeError with
    its traceback."""

    def __init__(self, bag: Path, track, truths: list):
        self.bag = Path(bag)
        self.wanted = [(c.topic, c.msgtype) for c in [track, *truths]]
        self.track = (track.topic, track.msgtype)

    def __enter__(self) -> DecodedBag:
        # fork where there is one: the child needs nothing of the parent but its arguments, and starts at once.
        context = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        self.receive, send = context.Pipe(duplex=False)
        self.child = context.Process(  # type: ignore[attr-defined]
            target=_read, args=(send, self.receive, self.bag, self.wanted, self.track), daemon=True)
        # A signal during the fork would be raised in an at-fork handler, which swallows it: hold it until
        # the child exists and this process can clean up after it.
        held = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
        try:
            self.child.start()
        finally:
            send.close()
        try:
            signal.pthread_sigmask(signal.SIG_SETMASK, held)      # a signal held until now is raised here
        except BaseException:
            self.__exit__()
            raise
        return self

    def __iter__(self) -> Iterator[Frame | Truth | str]:
        while True:
            try:
                batch = self.receive.recv()
            except EOFError:
                self.child.join(5)
                raise BagError(f"{self.bag}: the reading process ended without a word (exit code "
                               f"{self.child.exitcode})") from None
            if batch is None:
                return
            if isinstance(batch, BagError):
                raise batch
            if isinstance(batch, str):
                raise RuntimeError(f"the bag's reading process failed:\n{batch}")
            yield from _unpack(*batch)

    def __exit__(self, *exc) -> None:
        self.receive.close()
        if self.child.is_alive():
            self.child.terminate()
        self.child.join(5)


STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


def _read(send, receive, bag: Path, wanted: list[tuple[str, str]], track: tuple[str, str]) -> None:
    # Ctrl-C reaches the whole process group: the caller stops this process once it has cleaned up.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    receive.close()          # the caller's end: were the caller to die, sending fails and this process ends
    try:
        with bagio.open_bag(bag) as reader:
            connections = [c for c in reader.connections if (c.topic, c.msgtype) in wanted]
            events: list = []
            for conn, _, msg in bagio.messages(reader, connections):
                events.append(_decode(conn, msg, (conn.topic, conn.msgtype) == track))
                if len(events) == BATCH:
                    send.send(_pack(events))
                    events = []
            if events:
                send.send(_pack(events))
        send.send(None)
    except BrokenPipeError:
        pass                 # the caller is gone
    except BagError as e:
        send.send(e)
    except Exception:        # a bug: its traceback goes to the caller
        send.send(traceback.format_exc())
    finally:
        send.close()


def _decode(conn, msg, is_track: bool):
    try:
        if is_track:
            header, ids, positions = formats.read_frame(conn.msgtype, msg)
            return Frame(to_sec(header.stamp), ids, positions)
        return Truth(to_sec(msg.header.stamp), table.unpack(msg, table.EFFECTS))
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
