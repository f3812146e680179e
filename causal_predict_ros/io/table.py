"""PointCloud2 as a stamped, typed table (docs/interfaces.md, "Topics"): one codec for nodes and tools.

A table is a dict of equal-length 1-D numpy columns. ``pack`` lays them out little-endian, one point
per row, in the schema's field order; ``unpack`` reads any PointCloud2 by field *name* (so clouds from
other writers, with other field orders or extra fields, still decode) and raises :class:`TableError`
with a one-line reason for anything it cannot trust. Message objects are duck-typed: rclpy messages and
rosbags dataclasses both work, and this module imports neither.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import TableError

# sensor_msgs/PointField datatype codes and their little-endian numpy types.
INT8, UINT8, INT16, UINT16, INT32, UINT32, FLOAT32, FLOAT64 = range(1, 9)
DTYPES = {INT8: "i1", UINT8: "u1", INT16: "<i2", UINT16: "<u2", INT32: "<i4", UINT32: "<u4",
          FLOAT32: "<f4", FLOAT64: "<f8"}

Schema = tuple[tuple[str, int], ...]
TRACKS: Schema = (("x", FLOAT32), ("y", FLOAT32), ("z", FLOAT32), ("vx", FLOAT32), ("vy", FLOAT32),
                  ("id", UINT32))
TRACK_POSITIONS: Schema = (("x", FLOAT32), ("y", FLOAT32), ("id", UINT32))   # the fields a predictor reads
FORECASTS: Schema = (("x", FLOAT32), ("y", FLOAT32), ("z", FLOAT32), ("id", UINT32), ("step", UINT32),
                     ("t", FLOAT32))
EFFECTS: Schema = (("x", FLOAT32), ("y", FLOAT32), ("z", FLOAT32), ("agent_id", UINT32),
                   ("neighbor_id", UINT32), ("effect", FLOAT32), ("category", UINT8))


@dataclass(frozen=True)
class Packed:
    """The layout fields of a PointCloud2 holding a table (header excluded)."""
    fields: tuple[tuple[str, int, int], ...]   # (name, offset, datatype), count 1 each
    point_step: int
    width: int
    data: bytes


def _record_dtype(schema: Schema) -> np.dtype:
    return np.dtype([(name, DTYPES[code]) for name, code in schema])


def pack(schema: Schema, columns: dict) -> Packed:
    """Columns (name -> 1-D array, all the schema's fields, equal lengths) as PointCloud2 layout."""
    missing = [name for name, _ in schema if name not in columns]
    if missing:
        raise TableError(f"missing column(s) {', '.join(missing)}")
    lengths = {len(np.asarray(columns[name]).reshape(-1)) for name, _ in schema}
    if len(lengths) > 1:
        raise TableError(f"columns differ in length: {sorted(lengths)}")
    dtype = _record_dtype(schema)
    rows = np.empty(lengths.pop() if lengths else 0, dtype)
    for name, _ in schema:
        rows[name] = np.asarray(columns[name]).reshape(-1)
    layout = dtype.fields
    assert layout is not None       # a record dtype always has fields
    fields = tuple((name, layout[name][1], code) for name, code in schema)
    return Packed(fields, dtype.itemsize, len(rows), rows.tobytes())


def to_message(packed: Packed, cloud_type, field_type, header, data=bytes):
    """A PointCloud2 of ``cloud_type`` (rclpy's or rosbags') built from packed layout. ``data`` turns
    the bytes into what the message type stores (rosbags wants a uint8 numpy array)."""
    fields = [field_type(name=name, offset=offset, datatype=code, count=1) for name, offset, code in packed.fields]
    return cloud_type(header=header, height=1, width=packed.width, fields=fields, is_bigendian=False,
                      point_step=packed.point_step, row_step=packed.point_step * packed.width,
                      data=data(packed.data), is_dense=True)


def unpack(msg, schema: Schema, required: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """Columns of a PointCloud2 by field name. ``required`` (default: every schema field) must be present
    with the schema's datatype; other schema fields are read when present. Raises TableError."""
    required = tuple(name for name, _ in schema) if required is None else required
    if getattr(msg, "is_bigendian", False):
        raise TableError("big-endian clouds are not supported")
    height, width, step = int(msg.height), int(msg.width), int(msg.point_step)
    rows = height * width
    if rows and height != 1:
        raise TableError(f"expected height 1 (one row per point), got {height}")
    fields = tuple((f.name, int(f.offset), int(f.datatype), int(f.count)) for f in msg.fields)
    record = _layout(fields, step, schema, required)
    names = record.names or ()
    if rows == 0:
        return {name: np.zeros(0, record[name]) for name in names}
    data = msg.data
    try:
        buf = memoryview(data).cast("B")
    except TypeError:               # a list of ints (no buffer)
        buf = memoryview(bytes(data))
    if len(buf) < rows * step:
        raise TableError(f"data holds {len(buf)} bytes, {rows} rows of {step} need {rows * step}")
    points = np.frombuffer(buf, record, count=rows)
    return {name: points[name].copy() for name in names}


@lru_cache(maxsize=256)
def _layout(fields: tuple[tuple[str, int, int, int], ...], step: int, schema: Schema,
            required: tuple[str, ...]) -> np.dtype:
    """The record type that reads the schema's fields of clouds laid out as ``fields`` (name, offset,
    datatype, count) with ``point_step``; TableError for a layout it cannot trust. A stream repeats one
    layout, so each is checked once."""
    by_name = {name: (offset, code, count) for name, offset, code, count in fields}
    names, formats, offsets = [], [], []
    for name, code in schema:
        if name not in by_name:
            if name in required:
                raise TableError(f"missing field {name!r}")
            continue
        offset, datatype, count = by_name[name]
        if datatype != code:
            raise TableError(f"field {name!r} has datatype {datatype}, expected {code}")
        if count not in (0, 1):
            raise TableError(f"field {name!r} has count {count}, expected 1")
        if offset < 0:
            raise TableError(f"field {name!r} has a negative offset {offset}")
        if offset + np.dtype(DTYPES[code]).itemsize > step:
            raise TableError(f"field {name!r} at offset {offset} runs past point_step {step}")
        names.append(name)
        formats.append(DTYPES[code])
        offsets.append(offset)
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": max(step, 1)})
