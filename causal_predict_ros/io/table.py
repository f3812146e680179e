"""PointCloud2 as a stamped, typed table (docs/interfaces.md, "Topics"): one codec for nodes and tools.

A table is a dict of equal-length 1-D numpy columns. ``pack`` lays them out little-endian, one point
per row, in the schema's field order; ``unpack`` reads any PointCloud2 by field *name* (so clouds from
other writers, with other field orders or extra fields, still decode) and raises :class:`TableError`
with a one-line reason for anything it cannot trust. Message objects are duck-typed: rclpy messages and
rosbags dataclasses both work, and this module imports neither.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import TableError

# sensor_msgs/PointField datatype codes and their little-endian numpy types.
INT8, UINT8, INT16, UINT16, INT32, UINT32, FLOAT32, FLOAT64 = range(1, 9)
DTYPES = {INT8: "i1", UINT8: "u1", INT16: "<i2", UINT16: "<u2", INT32: "<i4", UINT32: "<u4",
          FLOAT32: "<f4", FLOAT64: "<f8"}

Schema = tuple[tuple[str, int], ...]
TRACKS: Schema = (("x", FLOAT32), ("y", FLOAT32), ("z", FLOAT32), ("vx", FLOAT32), ("vy", FLOAT32),
                  ("id", UINT32))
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
    data = msg.data
    buf = data.tobytes() if hasattr(data, "tobytes") else bytes(data)
    if rows and len(buf) < rows * step:
        raise TableError(f"data holds {len(buf)} bytes, {rows} rows of {step} need {rows * step}")
    by_name = {f.name: f for f in msg.fields}
    out = {}
    for name, code in schema:
        f = by_name.get(name)
        if f is None:
            if name in required:
                raise TableError(f"missing field {name!r}")
            continue
        if int(f.datatype) != code:
            raise TableError(f"field {name!r} has datatype {int(f.datatype)}, expected {code}")
        if int(f.count) not in (0, 1):
            raise TableError(f"field {name!r} has count {int(f.count)}, expected 1")
        size = np.dtype(DTYPES[code]).itemsize
        if int(f.offset) < 0:
            raise TableError(f"field {name!r} has a negative offset {int(f.offset)}")
        if int(f.offset) + size > step:
            raise TableError(f"field {name!r} at offset {int(f.offset)} runs past point_step {step}")
        if rows == 0:
            out[name] = np.zeros(0, DTYPES[code])
            continue
        view = np.ndarray((rows,), dtype=DTYPES[code], buffer=buf, offset=int(f.offset), strides=(step,))
        out[name] = view.copy()
    return out
