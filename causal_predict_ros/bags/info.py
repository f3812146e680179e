"""``bag info``: what ``ros2 bag info`` tells, plus the track topic, its format and the agents it holds."""
from __future__ import annotations

import sys
from typing import Any

import numpy as np

from ..errors import TableError
from ..files import write_json
from . import bagio, formats


def summary(bag) -> dict:
    with bagio.open_bag(bag) as reader:
        topics: list[dict[str, Any]] = [{"topic": c.topic, "type": c.msgtype, "messages": c.msgcount}
                                        for c in reader.connections]
        start, end = reader.start_time, reader.end_time
        track = formats.track_connection(reader.connections)
        count = sum(t["messages"] for t in topics)
        out = {"bag": str(bag), "storage": bagio.storage_of(bag), "messages": count, "topics": topics,
               "start_s": start * 1e-9 if count else None, "end_s": end * 1e-9 if count else None,
               "duration_s": (end - start) * 1e-9 if count else 0.0, "track_topic": None, "track_format": None,
               "agents": None, "malformed_track_messages": 0}
        if track is None:
            return out
        bagio.check_types(reader, [track])
        ids, anonymous, malformed, most = set(), False, 0, 0
        for conn, _, msg in bagio.messages(reader, [track]):
            try:
                _, frame_ids, pos = formats.read_frame(conn.msgtype, msg)
            except TableError:
                malformed += 1
                continue
            most = max(most, len(pos))
            if frame_ids is None:
                anonymous = True
            else:
                ids.update(np.asarray(frame_ids).tolist())
        out.update(track_topic=track.topic, track_format=track.msgtype, malformed_track_messages=malformed,
                   agents=None if anonymous else len(ids), most_agents_in_a_frame=most)
        return out


def run(args) -> int:
    info = summary(args.bag)
    if args.json:
        write_json(args.json, info)
    width = max([len(t["topic"]) for t in info["topics"]] + [5])
    print(f"bag:       {info['bag']} ({info['storage']})")
    if info["messages"]:
        print(f"duration:  {info['duration_s']:.3f} s, from {info['start_s']:.3f} to {info['end_s']:.3f} s")
    print(f"messages:  {info['messages']}")
    for t in info["topics"]:
        print(f"  {t['topic']:<{width}}  {t['messages']:>7}  {t['type']}")
    if info["track_topic"]:
        agents = "anonymous detections" if info["agents"] is None else f"{info['agents']} agents"
        print(f"tracks:    {info['track_topic']} ({info['track_format']}): {agents}, at most "
              f"{info['most_agents_in_a_frame']} in a frame, {info['malformed_track_messages']} malformed")
    else:
        print("tracks:    none found", file=sys.stderr)
    return 0
