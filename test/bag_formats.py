"""Writing one crowd into a bag in every track format ``bag convert`` reads, for the tests.

The third-party types (pedsim, HuNavSim, SPENCER, people, leg_tracker) are not installed anywhere: their
definitions below, with the fields the converter reads, are registered in a typestore and embedded in
the bag, as a real recording embeds them.
"""
from __future__ import annotations

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from causal_predict_ros.bags.bagio import write_bag
from causal_predict_ros.io import crowd, table

DEFINITIONS = {
    "pedsim_msgs/msg/AgentState": "std_msgs/Header header\nuint64 id\nuint16 type\nstring social_state\n"
                                  "geometry_msgs/Pose pose\ngeometry_msgs/Twist twist",
    "pedsim_msgs/msg/AgentStates": "std_msgs/Header header\npedsim_msgs/AgentState[] agent_states",
    "hunav_msgs/msg/Agent": "int32 id\nuint8 type\ngeometry_msgs/Pose position\nfloat64 yaw\n"
                            "geometry_msgs/Twist velocity",
    "hunav_msgs/msg/Agents": "std_msgs/Header header\nhunav_msgs/Agent[] agents",
    "spencer_tracking_msgs/msg/TrackedPerson": "uint64 track_id\nbool is_occluded\nbool is_matched\n"
                                               "geometry_msgs/PoseWithCovariance pose\n"
                                               "geometry_msgs/TwistWithCovariance twist",
    "spencer_tracking_msgs/msg/TrackedPersons": "std_msgs/Header header\n"
                                                "spencer_tracking_msgs/TrackedPerson[] tracks",
    "people_msgs/msg/Person": "string name\ngeometry_msgs/Point position\ngeometry_msgs/Point velocity\n"
                              "float64 reliability\nstring[] tagnames\nstring[] tags",
    "people_msgs/msg/People": "std_msgs/Header header\npeople_msgs/Person[] people",
    "leg_tracker/msg/Person": "geometry_msgs/Pose pose\nuint32 id",
    "leg_tracker/msg/PersonArray": "std_msgs/Header header\nleg_tracker/Person[] people",
}
FORMATS = ("sensor_msgs/msg/PointCloud2", "pedsim_msgs/msg/AgentStates", "hunav_msgs/msg/Agents",
           "spencer_tracking_msgs/msg/TrackedPersons", "people_msgs/msg/People", "people_msgs/msg/People#tags",
           "leg_tracker/msg/PersonArray", "visualization_msgs/msg/MarkerArray", "geometry_msgs/msg/PoseArray")


def typestore():
    store = get_typestore(Stores.ROS2_JAZZY)
    for name, text in DEFINITIONS.items():
        store.register(get_types_from_msg(text, name))
    return store


def _message(store, fmt: str, stamp: float, ids, pos):
    T = store.types
    sec = int(np.floor(stamp))
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=int(round(
        (stamp - sec) * 1e9))), frame_id="map")
    point = lambda x, y: T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0)  # noqa: E731
    quat = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    pose = lambda x, y: T["geometry_msgs/msg/Pose"](position=point(x, y), orientation=quat)  # noqa: E731
    vec = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    twist = T["geometry_msgs/msg/Twist"](linear=vec, angular=vec)
    cov = np.zeros(36)
    rows = list(zip([int(i) for i in ids], pos[:, 0], pos[:, 1]))
    if fmt == "sensor_msgs/msg/PointCloud2":
        packed = table.pack(table.TRACKS, crowd.tracks_columns(ids, pos, np.zeros_like(pos)))
        return table.to_message(packed, T["sensor_msgs/msg/PointCloud2"], T["sensor_msgs/msg/PointField"], header,
                                data=lambda b: np.frombuffer(b, np.uint8))
    if fmt == "pedsim_msgs/msg/AgentStates":
        return T[fmt](header=header, agent_states=[T["pedsim_msgs/msg/AgentState"](
            header=header, id=i, type=0, social_state="", pose=pose(x, y), twist=twist) for i, x, y in rows])
    if fmt == "hunav_msgs/msg/Agents":
        return T[fmt](header=header, agents=[T["hunav_msgs/msg/Agent"](id=i, type=0, position=pose(x, y), yaw=0.0,
                                                                       velocity=twist) for i, x, y in rows])
    if fmt == "spencer_tracking_msgs/msg/TrackedPersons":
        return T[fmt](header=header, tracks=[T["spencer_tracking_msgs/msg/TrackedPerson"](
            track_id=i, is_occluded=False, is_matched=True,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose(x, y), covariance=cov),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov)) for i, x, y in rows])
    if fmt.startswith("people_msgs/msg/People"):
        by_tag = fmt.endswith("#tags")
        return T["people_msgs/msg/People"](header=header, people=[T["people_msgs/msg/Person"](
            name=f"person {i}" if by_tag else str(i), position=point(x, y), velocity=point(0, 0), reliability=1.0,
            tagnames=["id"] if by_tag else [], tags=[str(i)] if by_tag else []) for i, x, y in rows])
    if fmt == "leg_tracker/msg/PersonArray":
        return T[fmt](header=header, people=[T["leg_tracker/msg/Person"](pose=pose(x, y), id=i) for i, x, y in rows])
    if fmt == "visualization_msgs/msg/MarkerArray":
        color = T["std_msgs/msg/ColorRGBA"](r=0.0, g=0.0, b=1.0, a=1.0)
        duration = T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0)
        markers = [T["visualization_msgs/msg/Marker"](
            header=header, ns="tracks", id=i, type=3, action=0, pose=pose(x, y), scale=vec, color=color,
            lifetime=duration, frame_locked=False, points=[], colors=[], texture_resource="",
            texture=T["sensor_msgs/msg/CompressedImage"](header=header, format="", data=np.zeros(0, np.uint8)),
            uv_coordinates=[], text="", mesh_resource="",
            mesh_file=T["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
            mesh_use_embedded_materials=False) for i, x, y in rows]
        return T[fmt](markers=markers)
    if fmt == "geometry_msgs/msg/PoseArray":
        return T[fmt](header=header, poses=[pose(x, y) for _, x, y in rows])
    raise ValueError(fmt)


def write_crowd(path, fmt: str, frames, storage: str = "mcap", topic: str = "/crowd/tracks", jitter_s: float = 0.0,
                seed: int = 0, extra=()) -> None:
    """A bag of ``frames`` [(stamp, ids, positions)] in track format ``fmt``; receive times are the stamps
    plus up to ``jitter_s`` of delay. ``extra``: more (topic, msgtype, stamp, message) to write."""
    store = typestore()
    msgtype = fmt.split("#")[0]
    rng = np.random.default_rng(seed)
    items = [(stamp + rng.uniform(0, jitter_s), topic, msgtype, _message(store, fmt, stamp, ids, pos))
             for stamp, ids, pos in frames]
    items += [(stamp, t, m, msg) for t, m, stamp, msg in extra]
    items.sort(key=lambda item: item[0])
    with write_bag(path, storage) as writer:
        conns = {}
        for _, t, m, _ in items:
            if t not in conns:
                conns[t] = writer.add_connection(t, m, typestore=store)
        for received, t, m, msg in items:
            writer.write(conns[t], int(received * 1e9), bytes(store.serialize_cdr(msg, m)))
