"""The track formats a bag can hold, read by field names from whatever definition the bag embeds.

Each reader takes a deserialised message and returns ``(header, ids, positions)``: ids (n,) int64, or
None for anonymous detections (PoseArray, which the predictor associates), positions (n, 2) in metres.
None of these message packages needs to be installed: rosbags builds the classes from the bag.
"""
from __future__ import annotations

import numpy as np

from ..errors import TableError
from ..io import crowd


def _positions(points) -> np.ndarray:
    return np.array([[p.x, p.y] for p in points], np.float64).reshape(-1, 2)


def _pointcloud(msg):
    return (msg.header, *crowd.read_track_positions(msg))


def _markers(msg):
    return crowd.read_marker_tracks(msg)


def _poses(msg):
    return msg.header, None, crowd.read_poses(msg)


def _pedsim(msg):            # pedsim_msgs/AgentStates: agent_states[].id, .pose
    agents = msg.agent_states
    return msg.header, np.array([a.id for a in agents], np.int64), _positions(a.pose.position for a in agents)


def _hunav(msg):             # hunav_msgs/Agents: agents[].id, .position (a Pose)
    agents = msg.agents
    return msg.header, np.array([a.id for a in agents], np.int64), _positions(a.position.position for a in agents)


def _spencer(msg):           # spencer_tracking_msgs/TrackedPersons: tracks[].track_id, .pose.pose
    tracks = msg.tracks
    return (msg.header, np.array([t.track_id for t in tracks], np.int64),
            _positions(t.pose.pose.position for t in tracks))


def _people_id(person) -> int:
    """people_msgs/Person carries no numeric id: the tracker puts it in ``name`` or in the tag ``id``."""
    text = person.name
    if "id" in list(person.tagnames):
        text = person.tags[list(person.tagnames).index("id")]
    try:
        return int(str(text).strip())
    except ValueError:
        raise TableError(f"people_msgs/Person id {text!r} is not an integer (name, or the tag 'id')") from None


def _people(msg):            # people_msgs/People: people[].name or tags, .position (a Point)
    people = msg.people
    return msg.header, np.array([_people_id(p) for p in people], np.int64), _positions(p.position for p in people)


def _leg_tracker(msg):       # leg_tracker/PersonArray: people[].id, .pose
    people = msg.people
    return msg.header, np.array([p.id for p in people], np.int64), _positions(p.pose.position for p in people)


READERS = {
    "sensor_msgs/msg/PointCloud2": _pointcloud,
    "pedsim_msgs/msg/AgentStates": _pedsim,
    "hunav_msgs/msg/Agents": _hunav,
    "spencer_tracking_msgs/msg/TrackedPersons": _spencer,
    "people_msgs/msg/People": _people,
    "leg_tracker/msg/PersonArray": _leg_tracker,
    "visualization_msgs/msg/MarkerArray": _markers,
    "geometry_msgs/msg/PoseArray": _poses,
}
# Which topic is the crowd when a bag holds several track-like ones: the project's own first, then the
# trackers, MarkerArray and PoseArray last (markers are often display only).
PREFERENCE = list(READERS)


def read_frame(msgtype: str, msg):
    """(header, ids or None, positions) of a tracks message; TableError when it is malformed."""
    try:
        return READERS[msgtype](msg)
    except (AttributeError, TypeError, IndexError, OverflowError) as e:   # missing fields; uint64 ids past int64
        raise TableError(f"{msgtype} message without the expected fields ({e})") from None


def is_tracks_cloud(conn) -> bool:
    """A PointCloud2 topic holds tracks only by the project's convention: its name ends in tracks."""
    return conn.topic.rstrip("/").endswith("tracks")


def track_connection(connections, topic: str | None = None):
    """The connection holding the crowd: ``topic`` if given, else the preferred track-like one; None when the
    bag has none."""
    if topic is not None:
        found = [c for c in connections if c.topic == topic]
        return found[0] if found else None
    candidates = [c for c in connections if c.msgtype in READERS
                  and (c.msgtype != "sensor_msgs/msg/PointCloud2" or is_tracks_cloud(c))
                  and not c.topic.endswith("markers")]
    if not candidates:
        candidates = [c for c in connections if c.msgtype == "visualization_msgs/msg/MarkerArray"]
    candidates.sort(key=lambda c: (PREFERENCE.index(c.msgtype), c.topic))
    return candidates[0] if candidates else None
