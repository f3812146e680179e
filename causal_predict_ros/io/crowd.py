"""The crowd topics' tables (docs/interfaces.md): tracks, forecasts and causal effects as table columns.

Builders turn arrays into columns for :func:`table.pack`; readers turn a decoded message back into
arrays. Nodes, the demo and the tools all go through these, so a topic has one definition. The track
readers also take the other accepted inputs (MarkerArray, PoseArray); messages are duck-typed, so
rclpy's classes and deserialised bag messages both work.
"""
from __future__ import annotations

import numpy as np

from ..constants import FRAME_DT as STEP_DT
from ..constants import PRED_FRAMES as PRED
from ..errors import TableError
from . import table

MARKER_ADD = 0   # visualization_msgs/Marker ADD (== MODIFY); other actions carry no position


def to_sec(stamp) -> float:
    """A builtin_interfaces/Time (a header's stamp) in seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def tracks_columns(ids, positions, velocities) -> dict:
    positions, velocities = np.asarray(positions).reshape(-1, 2), np.asarray(velocities).reshape(-1, 2)
    return {"x": positions[:, 0], "y": positions[:, 1], "z": np.zeros(len(positions)),
            "vx": velocities[:, 0], "vy": velocities[:, 1], "id": np.asarray(ids, np.uint32)}


def read_track_positions(msg) -> tuple[np.ndarray, np.ndarray]:
    """ids (n,) int64 and positions (n, 2): what the predictor reads of a tracks cloud."""
    c = table.unpack(msg, table.TRACK_POSITIONS)
    pos = np.empty((len(c["x"]), 2))
    pos[:, 0], pos[:, 1] = c["x"], c["y"]
    return c["id"].astype(np.int64), pos


def read_tracks(msg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ids (n,) int64, positions (n, 2), velocities (n, 2) (zeros when the cloud has no vx, vy)."""
    c = table.unpack(msg, table.TRACKS, required=("x", "y", "id"))
    pos, vel = np.empty((len(c["x"]), 2)), np.zeros((len(c["x"]), 2))
    pos[:, 0], pos[:, 1] = c["x"], c["y"]
    if "vx" in c and "vy" in c:
        vel[:, 0], vel[:, 1] = c["vx"], c["vy"]
    return c["id"].astype(np.int64), pos, vel


def read_marker_tracks(msg) -> tuple[object, np.ndarray, np.ndarray]:
    """A MarkerArray of tracks (marker id = agent id, pose = position): the header of the first ADD marker
    (publishers often lead with a DELETEALL marker whose stamp is zero), ids (n,) and positions (n, 2) of
    the ADD markers. TableError for an array without markers."""
    if not msg.markers:
        raise TableError("empty MarkerArray: no header to take the stamp from")
    adds = [m for m in msg.markers if m.action == MARKER_ADD]
    ids = np.array([m.id for m in adds], np.int64)
    pos = np.array([[m.pose.position.x, m.pose.position.y] for m in adds], np.float64).reshape(-1, 2)
    return (adds[0] if adds else msg.markers[0]).header, ids, pos


def read_poses(msg) -> np.ndarray:
    """A PoseArray's positions (n, 2); it has no ids (the predictor associates them)."""
    return np.array([[p.position.x, p.position.y] for p in msg.poses], np.float64).reshape(-1, 2)


def forecast_columns(ids, forecasts) -> dict:
    """One row per (agent, step 1..12); agents whose forecast is NaN are left out."""
    forecasts = np.asarray(forecasts).reshape(-1, PRED, 2)
    keep = np.isfinite(forecasts).all((-1, -2))
    f, ids = forecasts[keep], np.asarray(ids)[keep]
    steps = np.arange(1, PRED + 1)
    return {"x": f[..., 0].ravel(), "y": f[..., 1].ravel(), "z": np.zeros(f.shape[0] * PRED),
            "id": np.repeat(ids, PRED).astype(np.uint32), "step": np.tile(steps, len(ids)).astype(np.uint32),
            "t": np.tile(steps * STEP_DT, len(ids))}


def read_forecasts(msg) -> dict[int, np.ndarray]:
    """id -> (12, 2) forecast (steps missing from the message are NaN)."""
    c = table.unpack(msg, table.FORECASTS)
    out: dict[int, np.ndarray] = {}
    for i in np.unique(c["id"]):
        rows = c["id"] == i
        f = np.full((PRED, 2), np.nan)
        step = c["step"][rows].astype(int) - 1
        ok = (step >= 0) & (step < PRED)
        f[step[ok], 0], f[step[ok], 1] = c["x"][rows][ok], c["y"][rows][ok]
        out[int(i)] = f
    return out


def effect_columns(ids, positions, effects, category) -> dict:
    """One row per (agent i, neighbour j) with a finite effect; x, y, z are the neighbour's position."""
    ids = np.asarray(ids)
    positions = np.asarray(positions).reshape(-1, 2)
    effects = np.asarray(effects, dtype=np.float64)
    i, j = np.nonzero(np.isfinite(effects))
    return {"x": positions[j, 0], "y": positions[j, 1], "z": np.zeros(len(j)),
            "agent_id": ids[i].astype(np.uint32), "neighbor_id": ids[j].astype(np.uint32),
            "effect": effects[i, j], "category": np.asarray(category)[i, j].astype(np.uint8)}


def effects_by_pair(columns: dict) -> dict[tuple[int, int], tuple[float, int]]:
    """Effect table columns as (agent_id, neighbor_id) -> (effect, category)."""
    return {(int(a), int(b)): (float(e), int(k))
            for a, b, e, k in zip(columns["agent_id"], columns["neighbor_id"], columns["effect"], columns["category"])}


def read_effects(msg) -> dict[tuple[int, int], tuple[float, int]]:
    """(agent_id, neighbor_id) -> (effect, category)."""
    return effects_by_pair(table.unpack(msg, table.EFFECTS))
