"""Opening and writing rosbag2 bags (MCAP or sqlite3) with rosbags, with one-line errors.

A reader deserialises with the message definitions the bag embeds, so messages of packages that are not
installed (pedsim_msgs, spencer_tracking_msgs, ...) still decode; types without a definition fall back to
ROS 2 Jazzy's standard ones. Outputs are written beside their final path and renamed into it at the end,
so an interrupted write leaves nothing behind.
"""
from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import Connection
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore
from rosbags.typesys.base import Nodetype

from ..errors import BagError
from ..files import atomic_folder
from ..io import table

TRACKS_TOPIC = "/crowd/tracks"
GROUND_TRUTH_TOPIC = "/crowd/causal_effects_gt"
STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
# Added to the stamps of bags whose own time starts at 0 (ETH-UCY annotations, the simulator's clock): ROS
# time 0 means "unset" to use_sim_time, so a bag played with --clock must not start there.
TIME_OFFSET_NS = 1000 * 10**9


@cache
def jazzy():
    """ROS 2 Jazzy's standard message types (built once, on first use)."""
    return get_typestore(Stores.ROS2_JAZZY)


@contextmanager
def open_bag(path) -> Iterator[AnyReader]:
    """An open AnyReader on a rosbag2 folder (or its .mcap / .db3 file); BagError for anything else."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    if path.is_file() and path.suffix in (".mcap", ".db3"):
        path = path.parent
    if not (path / "metadata.yaml").is_file():
        raise BagError(f"{path}: not a rosbag2 bag (no metadata.yaml)")
    try:
        reader = AnyReader([path], default_typestore=jazzy())
        reader.open()
    except (AnyReaderError, OSError, KeyError, ValueError) as e:   # rosbags' ways of saying "not readable"
        raise BagError(f"{path}: cannot read the bag ({_first_line(e)})") from None
    try:
        yield reader
    finally:
        reader.close()


def messages(reader: AnyReader, connections) -> Iterator[tuple[Connection, int, Any]]:
    """(connection, receive time ns, message) in receive order; a message that does not decode raises
    BagError naming its topic (a truncated or corrupt bag). No connections: no messages (rosbags would
    read every topic)."""
    if not connections:
        return
    try:
        for conn, t, raw in reader.messages(connections=connections):
            yield conn, t, reader.deserialize(raw, conn.msgtype)
    except BagError:
        raise
    except Exception as e:                 # rosbags raises many kinds for a damaged file
        raise BagError(f"cannot read the bag's messages ({type(e).__name__}: {_first_line(e)})") from None


def raw_messages(reader: AnyReader, connections) -> Iterator[tuple[Connection, int, bytes]]:
    """(connection, receive time ns, serialized message as recorded) in receive order, for a player that
    publishes the bytes as they are; BagError for a damaged bag, as :func:`messages`."""
    try:
        for conn, t, raw in reader.messages(connections=connections):
            yield conn, t, bytes(raw)
    except Exception as e:                 # rosbags raises many kinds for a damaged file
        raise BagError(f"cannot read the bag's messages ({type(e).__name__}: {_first_line(e)})") from None


def check_types(reader: AnyReader, connections) -> None:
    """BagError for a connection whose type the bag does not define and ROS 2 Jazzy does not know."""
    for c in connections:
        if c.msgtype not in reader.typestore.types and c.msgtype not in jazzy().types:
            raise BagError(f"topic {c.topic}: type {c.msgtype} has no definition in the bag")


@contextmanager
def write_bag(path, storage: str = "mcap") -> Iterator[Writer]:
    """A Writer for a new bag at ``path``, filled in a temporary folder beside it and renamed to ``path``
    when the block succeeds (files.atomic_folder); BagError when ``path`` exists or cannot be written."""
    if storage not in STORAGES:
        raise BagError(f"storage must be one of {', '.join(STORAGES)}, not {storage!r}")
    path = Path(path)
    with atomic_folder(path, BagError) as tmp:
        # rosbags writes into a folder it creates itself: a subfolder, whose files then move up.
        inner = tmp / "bag"
        try:
            writer = Writer(inner, version=9, storage_plugin=STORAGES[storage])
            writer.open()
            try:
                yield writer
            finally:
                writer.close()
        except WriterError as e:
            raise BagError(f"{path}: {_first_line(e)}") from None
        for f in inner.iterdir():
            f.rename(tmp / f.name)
        inner.rmdir()


def cloud_cdr(schema, columns: dict, stamp_ns: int, frame_id: str = "map") -> bytes:
    """A table (io/table.py) as the CDR bytes of a rosbags PointCloud2 stamped ``stamp_ns``, for Writer.write
    on a connection of type POINTCLOUD2."""
    types = jazzy().types
    stamp = types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    header = types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)
    msg = table.to_message(table.pack(schema, columns), types[POINTCLOUD2], types["sensor_msgs/msg/PointField"],
                           header, data=lambda b: np.frombuffer(b, np.uint8))
    return jazzy().serialize_cdr(msg, POINTCLOUD2)


def add_connection(writer: Writer, topic: str, msgtype: str):
    """A connection of ``writer`` whose definition the bag embeds, as rosbag2 does: ROS 2 Jazzy's for the
    standard types, else the .msg files installed with the type's package and its dependencies. BagError when
    the definition cannot be found (an .idl-only type, a package installed without its share/ folder)."""
    store = jazzy() if msgtype in jazzy().types else _installed_types(msgtype)
    return writer.add_connection(topic, msgtype, typestore=store)


@cache
def _installed_store():
    """A typestore of our own for the non-standard types (the shared Jazzy one stays as shipped)."""
    return get_typestore(Stores.ROS2_JAZZY)


def _installed_types(msgtype: str):
    """The installed-types store, with ``msgtype`` and the types it uses registered from their .msg files
    (share/<package>/msg/<Name>.msg under AMENT_PREFIX_PATH, else this Python's prefix, as the pip wheels
    install them)."""
    store = _installed_store()
    found: dict = {}
    todo = [msgtype]
    while todo:
        name = todo.pop()
        if name in found or name in store.types:
            continue
        try:
            parsed = get_types_from_msg(_msg_file(name).read_text(), name)
        except TypesysError as e:
            raise BagError(f"type {name}: cannot parse its definition ({_first_line(e)})") from None
        found.update(parsed)
        todo += [t for _, fields in parsed.values() for t in map(_field_type, fields) if t]
    try:
        store.register(found)
    except TypesysError as e:
        raise BagError(f"type {msgtype}: {_first_line(e)}") from None
    return store


def _field_type(field) -> str | None:
    """The message type a parsed field refers to (through an array or sequence), None for a base type."""
    _, (kind, detail) = field
    if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        kind, detail = detail[0]
    return detail if kind == Nodetype.NAME else None


def _msg_file(msgtype: str) -> Path:
    package, kind, name = (msgtype.split("/") + ["", ""])[:3]
    if kind != "msg":
        raise BagError(f"type {msgtype}: not a message type (package/msg/Name)")
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    for prefix in prefixes:
        path = Path(prefix) / "share" / package / "msg" / f"{name}.msg"
        if path.is_file():
            return path
    raise BagError(f"type {msgtype}: no message definition installed (share/{package}/msg/{name}.msg)")


def storage_of(path) -> str:
    """``mcap`` or ``sqlite3``, by the bag's files."""
    path = Path(path)
    folder = path.parent if path.is_file() else path
    return "mcap" if any(folder.glob("*.mcap")) else "sqlite3"


def _first_line(e: BaseException) -> str:
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__
