"""What both nodes share: parameters with descriptions and ranges, stamps, clouds, markers, main()."""
from __future__ import annotations

import gc
import signal
import sys
import threading

import numpy as np
import rclpy
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker

from ..errors import CausalPredictError, ParameterError
from ..io import table
from ..io.crowd import to_sec  # noqa: F401 (the nodes' name for it)


def declare(node, name: str, default, description: str, *, low=None, high=None, choices=None,
            read_only: bool = True):
    """Declare a parameter with its description (and range or choices); return its value.

    A value outside the range or choices raises ParameterError with the parameter's name."""
    desc = ParameterDescriptor(description=description, read_only=read_only)
    if choices:
        desc.additional_constraints = f"one of: {', '.join(choices)}"
    if low is not None and isinstance(default, float):
        desc.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
    elif low is not None and isinstance(default, int) and not isinstance(default, bool):
        desc.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
    try:
        value = node.declare_parameter(name, default, desc).value
    except ParameterException as e:
        raise ParameterError(f"parameter {name}: {e}") from None
    if choices and value not in choices:
        raise ParameterError(f"parameter {name} must be one of {', '.join(choices)}, not {value!r}")
    return value


def to_time(seconds: float) -> Time:
    ns = int(round(seconds * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def cloud(schema, columns: dict, header: Header) -> PointCloud2:
    return table.to_message(table.pack(schema, columns), PointCloud2, PointField, header)


def color(r, g, b, a=1.0) -> ColorRGBA:
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


EFFECT_SCALE = 0.5      # m: the effect drawn fully red


def effect_color(effect: float, scale: float = EFFECT_SCALE) -> ColorRGBA:
    """Faint grey for no effect to opaque red at ``scale`` metres and above."""
    s = float(np.clip(effect / scale, 0.0, 1.0))
    return color(0.6 + 0.4 * s, 0.6 * (1 - s), 0.6 * (1 - s), 0.3 + 0.7 * s)


_LEVELS = 32
_PALETTE = [effect_color(k / _LEVELS * EFFECT_SCALE) for k in range(_LEVELS + 1)]


def effect_colors(effects: np.ndarray) -> list[ColorRGBA]:
    """effect_color of each effect (m), from a palette of 33 shared levels: a dense crowd's frame has
    hundreds of causal links, and a colour message built for each cost as much as the forecasts."""
    levels = np.rint(np.clip(np.asarray(effects, float) / EFFECT_SCALE, 0.0, 1.0) * _LEVELS).astype(int)
    return [_PALETTE[k] for k in levels]


def marker(header: Header, ns: str, marker_id: int, kind: int, scale: float, rgba: ColorRGBA) -> Marker:
    m = Marker(header=header, ns=ns, id=int(marker_id) & 0x7FFFFFFF, type=kind, action=Marker.ADD)
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = float(scale)
    m.color = rgba
    m.lifetime = Duration()
    m.frame_locked = False
    return m


def point(x, y, z=0.0) -> Point:
    return Point(x=float(x), y=float(y), z=float(z))


def heard(publisher) -> bool:
    """Whether the topic has a subscriber: an output that costs more than it is worth unread is made only
    then (a query of the middleware's matched readers, 1.6-2.2 us: docs/notebook/2026-12-21-idle-markers.md)."""
    return publisher.get_subscription_count() > 0


def publish_if_heard(publisher, build) -> None:
    """Build and publish ``build()`` only where the topic has a subscriber (``heard``). For display
    messages: the markers of a dense crowd, hundreds of small messages to build and convert every
    frame, took 6-14% of a core in the predictor node with nobody drawing them (the same notebook).
    Their ids are remembered only when published (MarkerIds), so when publishing resumes the first
    message deletes the markers whose agents left meanwhile, for a display that kept them."""
    if heard(publisher):
        publisher.publish(build())


class MarkerIds:
    """Remembers which marker ids of a namespace were published, to delete the ones that vanish."""

    def __init__(self, ns: str):
        self.ns, self.live = ns, set()

    def deletions(self, header: Header, now_ids) -> list[Marker]:
        now = {int(i) & 0x7FFFFFFF for i in now_ids}
        gone = [Marker(header=header, ns=self.ns, id=i, action=Marker.DELETE) for i in sorted(self.live - now)]
        self.live = now
        return gone


def main_for(node_class, args=None) -> int:
    """Run one node until SIGINT/SIGTERM; an expected failure at start-up (a bad parameter, a model that
    will not load) is a one-line error and exit status 2, anything else a bug with its traceback.

    rclpy's own signal handler would shut the context down at once, under the node's worker threads,
    which then fail to publish. Instead a signal only asks the spin loop to stop, and the node is torn
    down in order while the context is still valid: its workers and child process first (``close``),
    then the executor, the node and the context.

    One thread spins: the nodes' callbacks (and rclpy's /clock and parameter ones) all sit in the node's
    default, mutually exclusive callback group, so a thread pool never ran two at once; it only cost each wake-up
    (a sim-time node wakes for every /clock message) twice the CPU, 2.4 ms against 1.1 ms a tick for a
    predictor (docs/notebook/2026-12-20-clock-ticks.md)."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node = executor = None
    try:
        node = node_class()
        # What the node loaded (rclpy, torch, numba, its model: some 200,000 objects) lives as long as it
        # does. Left to the collector, each full collection walks all of it, a quarter of a second or more
        # holding the interpreter lock, in which no forecast moves (docs/interfaces.md); frozen, a full
        # collection walks only what came later.
        gc.collect()
        gc.freeze()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except CausalPredictError as e:
        print(f"{node_class.__name__}: error: {e}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.close()
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
