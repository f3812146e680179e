"""``causal-predict bag record``: a node that writes what it hears on some (or all) topics into a new bag.

Topics and their types come from the ROS graph, read at start and every second after: a topic is recorded
from the first check that sees a publisher of it (only then is its type known), so with ``--topics`` a topic
may join the recording late, and without it every topic that someone publishes joins (hidden ones, with a
name part starting with ``_``, excepted, as in ``ros2 bag record --all``). Subscriptions are raw: messages
are written as the serialized bytes that arrived, with the time DDS received them (system clock, ns) or,
with ``--use-sim-time``, the ROS time of the latest ``/clock`` when the message is taken (a stack that runs
on simulated time records on it, so that ``bag play --clock`` replays that time; messages heard before
the first ``/clock`` have no time and are left out, counted), and the bag embeds each type's definition
(bagio.add_connection). The bag is written in a temporary folder and
renamed into place once it is closed (bagio.write_bag), after SIGINT, SIGTERM or ``--duration``, so what
appears at ``--out`` is always a complete bag, an empty one if nothing was heard.

QoS: each subscription matches the publishers that exist when it is made, as ros2 bag record does. It is
reliable when every publisher is reliable (a best-effort subscription would get no retransmission of the
fragments of a large cloud lost on the way) and best effort otherwise (a reliable subscription hears no
best-effort publisher); transient local when every publisher is, so a latched topic's last messages are
recorded too. A publisher that joins later and that the subscription cannot hear (best effort under a
reliable subscription, volatile under a transient-local one) makes the next graph check replace the
subscription with one that hears everybody; the few messages in flight during the swap may be lost.
"""
from __future__ import annotations

import importlib
import os
import signal
import sys
import threading
import time
from collections import Counter
from contextlib import contextmanager
from functools import partial

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidTopicNameException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.validate_full_topic_name import validate_full_topic_name

from ..bags import bagio
from ..errors import BagError, UsageError

GRAPH_PERIOD = 1.0   # s between graph checks
DEPTH = 100          # messages a subscription buffers while a write is under way (bursts of small messages)


def run(args) -> int:
    if args.duration is not None and not args.duration > 0:
        raise UsageError(f"--duration must be > 0 s, not {args.duration:g}")
    topics = topic_names(args.topics)
    # Signals count from here: one that comes while DDS starts still ends in a complete (empty) bag.
    with stop_on_signals() as stop, bagio.write_bag(args.out, args.storage) as writer:   # an existing --out: BagError
        counts, before_clock = record(writer, topics, args.duration, stop, args.use_sim_time)
    recorded = ", ".join(f"{t} {n}" for t, n in sorted(counts.items())) or "no topic"
    skipped = f"; {before_clock} heard before the first /clock, left out" if before_clock else ""
    print(f"bag record: wrote {args.out}: {sum(counts.values())} messages ({recorded}){skipped}", file=sys.stderr)
    return 0


def record(writer, topics: list[str] | None, duration: float | None, stop,
           sim_time: bool = False) -> tuple[Counter, int]:
    """Spin a recorder node until ``stop`` is set or ``duration`` has passed (wall time): messages per topic
    (a topic asked for and never seen with 0), and how many were heard before the first /clock (with
    ``sim_time``). The node, executor and context are gone when this returns, the writer open."""
    # rclpy's own handler would shut the context down under the spinning executor (nodes/common.py main_for).
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    node = executor = None
    try:
        node = Recorder(writer, topics, sim_time)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        end = None if duration is None else time.monotonic() + duration
        while not stop.is_set() and rclpy.ok():
            left = 0.1 if end is None else min(0.1, end - time.monotonic())
            if left <= 0:
                break
            executor.spin_once(timeout_sec=left)
        drain(executor, node)
        return Counter({**dict.fromkeys(topics or [], 0), **node.counts}), node.before_clock
    finally:
        # In order, while the context is valid: once the executor is shut down no callback (no write) runs.
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def drain(executor, node, limit: float = 1.0) -> None:
    """Write what has arrived but not been taken yet (a publisher may have seen it acknowledged): spin
    until a spin writes nothing, ``limit`` s at most."""
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        before = node.counts.total()
        executor.spin_once(timeout_sec=0.02)
        if node.counts.total() == before:
            return


class Recorder(Node):
    def __init__(self, writer, topics: list[str] | None, sim_time: bool = False):
        # A name of its own per process (two recorders may run); no rosout, or it would record its own logs.
        super().__init__(f"bag_recorder_{os.getpid()}", enable_rosout=False, start_parameter_services=False,
                         parameter_overrides=[Parameter("use_sim_time", value=sim_time)])
        self.writer, self.topics, self.sim_time = writer, topics, sim_time
        self.before_clock = 0
        self.counts: Counter = Counter()
        self.connections: dict[str, object] = {}          # topic -> bag connection, kept across re-subscriptions
        self.subscribed: dict[str, tuple] = {}            # topic -> (subscription, its QoS)
        self.skipped: set[str] = set()                    # topics warned about once and left out
        self.check_graph()
        # On the steady clock: with use_sim_time the node's own clock stands still until /clock is heard.
        self.create_timer(GRAPH_PERIOD, self.check_graph, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def check_graph(self) -> None:
        names = dict(self.get_topic_names_and_types())
        for topic in self.topics or [t for t in names if not _hidden(t)]:
            if topic in self.skipped or topic not in names:
                continue
            me = (self.get_name(), self.get_namespace())
            publishers = [p for p in self.get_publishers_info_by_topic(topic) if (p.node_name, p.node_namespace) != me]
            if publishers:
                self.follow(topic, publishers)

    def follow(self, topic: str, publishers) -> None:
        """Subscribe to ``topic``, or subscribe again, looser, when a publisher joined that it cannot hear."""
        needed = matching_qos(publishers)
        current = self.subscribed.get(topic)
        if current is not None and hears(current[1], needed):
            return
        if topic not in self.connections and not self.add_connection(topic, publishers):
            return
        if current is not None:
            self.destroy_subscription(current[0])
            needed = loosest(current[1], needed)
        conn = self.connections[topic]
        sub = self.create_subscription(message_class(conn.msgtype), topic, partial(self.write, conn), needed, raw=True)
        self.subscribed[topic] = (sub, needed)

    def add_connection(self, topic: str, publishers) -> bool:
        msgtype = publishers[0].topic_type
        if len({p.topic_type for p in publishers}) > 1:
            self.get_logger().warning(f"{topic} is published with several types; recording {msgtype}")
        try:
            if message_class(msgtype) is None:
                raise BagError(f"type {msgtype} has no Python message class here")
            self.connections[topic] = bagio.add_connection(self.writer, topic, msgtype)
            return True
        except BagError as e:
            self.get_logger().warning(f"not recording {topic}: {e}")
            self.skipped.add(topic)
            return False

    def write(self, conn, data: bytes, info: dict) -> None:
        if self.sim_time:
            stamp = self.get_clock().now().nanoseconds
            if stamp == 0:                  # no /clock yet: ROS time 0 means "unset"
                self.before_clock += 1
                return
        else:   # the time DDS received the message, not the callback's: the executor's delay stays out of the bag
            stamp = info.get("received_timestamp") or time.time_ns()
        self.writer.write(conn, stamp, data)
        self.counts[conn.topic] += 1


def qos(reliable: bool, latched: bool) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def matching_qos(publishers) -> QoSProfile:
    """The QoS that hears every one of ``publishers`` and asks for as much as all of them offer."""
    offered = [p.qos_profile for p in publishers]
    return qos(all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered),
               all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered))


def hears(subscribed: QoSProfile, needed: QoSProfile) -> bool:
    """Whether a subscription of QoS ``subscribed`` hears the publishers that ``needed`` was made for."""
    return (subscribed.reliability in (ReliabilityPolicy.BEST_EFFORT, needed.reliability)
            and subscribed.durability in (DurabilityPolicy.VOLATILE, needed.durability))


def loosest(a: QoSProfile, b: QoSProfile) -> QoSProfile:
    """A QoS that hears what ``a`` or ``b`` hears: a subscription is only loosened, never tightened again, so
    the publishers it was loosened for stay heard."""
    return qos(a.reliability == b.reliability == ReliabilityPolicy.RELIABLE,
               a.durability == b.durability == DurabilityPolicy.TRANSIENT_LOCAL)


def message_class(msgtype: str):
    """The rclpy class of ``package/msg/Name`` (what rosidl_runtime_py's get_message does: it is not among
    the pip wheels), None when its package is not installed for Python. Shared with bag_player."""
    package, kind, name = (msgtype.split("/") + ["", ""])[:3]
    try:
        return getattr(importlib.import_module(f"{package}.{kind}"), name) if kind == "msg" and name else None
    except (ImportError, AttributeError, ValueError):
        return None


def _hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/"))


def topic_names(topics: list[str] | None) -> list[str] | None:
    """``--topics`` as fully qualified names (a relative name is taken from the root, as for a node in no
    namespace), without repeats; UsageError for an invalid one. Shared with bag_player."""
    if topics is None:
        return None
    out = []
    for t in topics:
        name = t if t.startswith("/") else "/" + t
        try:
            validate_full_topic_name(name)
        except InvalidTopicNameException:
            raise UsageError(f"--topics: {t!r} is not a valid topic name") from None
        out.append(name)
    return list(dict.fromkeys(out))


@contextmanager
def stop_on_signals():
    """An Event that SIGINT and SIGTERM set while the block runs; the previous handlers come back after it.
    Shared with bag_player."""
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
