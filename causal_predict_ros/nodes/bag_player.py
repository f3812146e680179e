"""``causal-predict bag play``: publish a bag's messages on their recorded topics at their recorded pace.

Messages go out as the serialized bytes the bag holds, in receive order, spaced as they were received
divided by ``--rate``; the first one at once. ``--loop`` starts again at the end. With ``--clock``, /clock
carries the bag's time: the receive time of each message, just before it is published, and in between
ticks at ``--clock-hz`` a wall second (40 by default, as ros2 bag play's), so that nodes with use_sim_time
see time advance smoothly. The ticks follow the wall clock, not bag time, because each /clock message
costs every sim-time node about a millisecond of CPU in its executor: ticks every 0.01 s of bag time
were 400 a second at --rate 4, and took most of a core from a predictor, which then forecast fewer
frames (docs/notebook/2026-12-20-clock-ticks.md). Simulated time then moves in steps of rate / clock-hz
bag seconds between messages (0.1 s at --rate 4): a sim-time timer faster than clock-hz / rate fires
once a tick, so raise --clock-hz for one. When a loop starts again, time jumps back to the bag's
start, as with ros2 bag play. A recorded /clock is then left out. A topic whose type has no Python
message class here (its package is not installed) is left out with a warning.

QoS: every publisher (/clock too) is reliable, volatile, depth 10: a reliable publisher reaches reliable and
best-effort subscribers alike, and keep-last 10 is ROS's default, which never blocks on a slow subscriber.
(ros2 bag play would offer each topic's recorded QoS; our recorder does not store it.)

Discovery: before the first message the player waits, at most 2 s and with no option to change it, until
every publisher has a subscriber and no new one has matched for 0.25 s (the subscriber's side matches our
publisher a little after ours matches it, and a volatile reader drops what came before). Discovery takes
0.1-1 s on loopback, and without the wait the first messages would go to nobody. ros2 bag play does not
wait at all, and this one never waits longer: a topic that nobody listens to costs 2 s at start, never a
hang, and on a machine so loaded that discovery takes longer the first messages are lost, as with ros2
bag play. After the last message it waits (at most 1 s) for subscribers to acknowledge the tail, which a
publisher destroyed at once could leave undelivered.
"""
from __future__ import annotations

import os
import sys
import time

import rclpy
from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from ..bags import bagio
from ..errors import BagError, UsageError
from .bag_recorder import message_class, stop_on_signals, topic_names

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)
CLOCK_TOPIC = "/clock"
MATCH_WAIT = 2.0       # s, at most, for subscribers before the first message
SETTLE = 0.25          # s without a new match before the first message
ACK_WAIT = 1.0         # s, at most, for the last messages to be acknowledged
MAX_CLOCK_HZ = 1000.0  # /clock ticks a wall second, at most


def run(args) -> int:
    if not args.rate > 0:
        raise UsageError(f"--rate must be > 0, not {args.rate:g}")
    if not 0 < args.clock_hz <= MAX_CLOCK_HZ:
        raise UsageError(f"--clock-hz must be > 0 and <= {MAX_CLOCK_HZ:g}, not {args.clock_hz:g}")
    topics = topic_names(args.topics)
    with bagio.open_bag(args.bag) as reader, stop_on_signals() as stop:   # a bad bag fails before DDS starts
        connections = selected(reader.connections, topics, args.clock)
        player, passes = play_bag(reader, connections, args, stop)
    n = len(player.topics)
    print(f"bag play: {player.sent} messages on {n} topic{'s' * (n != 1)}, {passes} pass{'es' * (passes != 1)}"
          f"{', stopped' if stop.is_set() else ''}", file=sys.stderr)
    return 0


def play_bag(reader, connections, args, stop) -> tuple[Player, int]:
    """A node that plays ``connections`` once, or until ``stop`` with --loop: the player and the passes
    completed. The node and the context are gone when this returns."""
    # rclpy's own handler would shut the context down under the publishers (nodes/common.py main_for).
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = Node(f"bag_player_{os.getpid()}", enable_rosout=False, start_parameter_services=False)
        publishers = make_publishers(node, connections)
        clock = node.create_publisher(Clock, CLOCK_TOPIC, QOS) if args.clock else None
        waiting = list(dict.fromkeys(publishers.values())) + ([clock] if clock else [])
        wait_for_subscribers(waiting, stop)
        player = Player(publishers, clock, args.rate, stop, args.clock_hz)
        playing = [c for c in connections if c.id in publishers]
        passes = 0
        while not stop.is_set() and player.play(reader, playing):
            passes += 1
            if not args.loop:
                break
        if not stop.is_set():
            wait_for_acks(waiting)
        return player, passes
    finally:
        # The publishers go with the node, before the context they live in.
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def selected(connections, topics: list[str] | None, clock: bool) -> list:
    """The bag's connections to play: those of ``topics`` (all by default), without a recorded /clock when
    the player makes its own."""
    if topics is not None:
        in_bag = {c.topic for c in connections}
        if not in_bag & set(topics):
            raise BagError(f"none of --topics is in the bag (it has {', '.join(sorted(in_bag)) or 'no topic'})")
        for t in sorted(set(topics) - in_bag):
            warn(f"{t} is not in the bag")
        connections = [c for c in connections if c.topic in topics]
    if clock and any(c.topic == CLOCK_TOPIC for c in connections):
        warn(f"--clock: the bag's own {CLOCK_TOPIC} is not played")
        connections = [c for c in connections if c.topic != CLOCK_TOPIC]
    return connections


def make_publishers(node: Node, connections) -> dict:
    """connection id -> publisher of its topic (one per topic); topics that cannot be published here are
    left out with one warning each."""
    by_topic: dict[str, tuple] = {}       # topic -> (type, publisher or None)
    out = {}
    for c in connections:
        if c.topic not in by_topic:
            kind = message_class(c.msgtype)
            fmt = getattr(c.ext, "serialization_format", "cdr")
            pub = None
            if kind is None:
                warn(f"skipping {c.topic}: type {c.msgtype} has no Python message class here")
            elif fmt != "cdr":
                warn(f"skipping {c.topic}: its messages are serialized as {fmt}, not cdr")
            else:
                pub = node.create_publisher(kind, c.topic, QOS)
            by_topic[c.topic] = (c.msgtype, pub)
        msgtype, pub = by_topic[c.topic]
        if pub is not None and msgtype != c.msgtype:
            warn(f"skipping the {c.msgtype} messages of {c.topic}: it is played as {msgtype}")
        elif pub is not None:
            out[c.id] = pub
    return out


def wait_for_subscribers(publishers, stop) -> None:
    """Until every publisher has a subscriber and their counts have not changed for ``SETTLE`` s, so that
    the subscribers' side has matched our publishers too and the nodes discovered in the same round have
    shown up; ``MATCH_WAIT`` s at most (see the module docstring)."""
    deadline = time.monotonic() + MATCH_WAIT
    counts, since = None, time.monotonic()
    while publishers and time.monotonic() < deadline:
        now = [p.get_subscription_count() for p in publishers]
        if now != counts:
            counts, since = now, time.monotonic()
        elif all(now) and time.monotonic() - since >= SETTLE:
            return
        if stop.wait(0.02):
            return


def wait_for_acks(publishers) -> None:
    deadline = time.monotonic() + ACK_WAIT
    for p in publishers:
        left = deadline - time.monotonic()
        if left <= 0 or not p.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
            return


class Player:
    """One pass over the bag at a time, paced on the monotonic clock; ``sent`` counts over all passes."""

    def __init__(self, publishers: dict, clock, rate: float, stop, clock_hz: float):
        self.publishers, self.clock, self.rate, self.stop = publishers, clock, rate, stop
        self.tick_ns = max(1, round(rate * 1e9 / clock_hz))     # bag time between two ticks
        self.sent = 0
        self.topics: set[str] = set()     # those with a message published

    def play(self, reader, connections) -> int:
        """Play the bag once: the messages published (fewer than the bag's when stopped)."""
        if not connections:          # (rosbags reads every connection when given none)
            return 0
        sent = 0
        self.start = self.t0 = last_clock = None
        for conn, t, raw in bagio.raw_messages(reader, connections):
            if self.start is None:
                self.start, self.t0 = time.monotonic(), t
            if self.clock is not None:
                # The ticks between the previous message and this one, then this one's receive time (once for
                # messages received at the same time).
                while last_clock is not None and last_clock + self.tick_ns < t:
                    last_clock += self.tick_ns
                    if not self.wait_for(last_clock):
                        return sent
                    self.publish_clock(last_clock)
            if not self.wait_for(t):
                return sent
            if self.clock is not None and (last_clock is None or t > last_clock):
                self.publish_clock(t)
                last_clock = t
            self.publishers[conn.id].publish(raw)
            sent += 1
            self.sent += 1
            self.topics.add(conn.topic)
        return sent

    def wait_for(self, bag_ns: int) -> bool:
        """Sleep until the wall time of bag time ``bag_ns`` in this pass; False when stopped instead."""
        at = self.start + (bag_ns - self.t0) / 1e9 / self.rate
        return not self.stop.wait(max(0.0, at - time.monotonic()))

    def publish_clock(self, ns: int) -> None:
        self.clock.publish(Clock(clock=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)))


def warn(text: str) -> None:
    print(f"bag play: warning: {text}", file=sys.stderr)
