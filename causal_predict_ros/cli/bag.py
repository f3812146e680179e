"""``causal-predict bag {record,info,play,from-ethucy,convert,eval}``: rosbag2 bags with no ROS install.

The parsers live here; each command's work is in its own module, imported when it runs (record and play
need rclpy and live in nodes/, the rest is plain Python in bags/).
"""
from __future__ import annotations

import importlib
from pathlib import Path

from ..bags.bagio import STORAGES
from ..constants import EFFECT_ESTIMATOR_HELP, EFFECT_ESTIMATORS, PLAY_CLOCK_HZ


def _lazy(module: str, function: str = "run"):
    """A run function that imports its module only when the command runs (rclpy, torch stay unloaded)."""
    def run(args):
        return getattr(importlib.import_module(module, __package__), function)(args)
    return run


def add_parser(sub) -> None:
    p = sub.add_parser("bag", help="record, inspect, play, convert and evaluate rosbag2 bags")
    s = p.add_subparsers(dest="bag_command", metavar="BAG_COMMAND", required=True)

    rec = s.add_parser("record", help="subscribe to topics and write a bag (a stand-in for ros2 bag record)",
                       description="Record topics into a new bag until SIGINT or --duration; the bag is complete "
                                   "and readable either way.")
    rec.add_argument("--out", required=True, type=Path, help="bag folder to create")
    rec.add_argument("--topics", nargs="+", help="topics to record (default: every topic seen)")
    rec.add_argument("--duration", type=float, help="seconds to record (default: until SIGINT)")
    rec.add_argument("--storage", choices=sorted(STORAGES), default="mcap")
    rec.add_argument("--use-sim-time", action="store_true",
                     help="stamp messages with the ROS time of /clock instead of the system clock")
    rec.set_defaults(run=_lazy("..nodes.bag_recorder"))

    info = s.add_parser("info", help="topics, types, counts, time span, the track topic and its agents")
    info.add_argument("bag", type=Path)
    info.add_argument("--json", type=Path, help="also write the summary here")
    info.set_defaults(run=_lazy("..bags.info"))

    play = s.add_parser("play", help="publish a bag's messages at their recorded pace (a stand-in for ros2 bag "
                                     "play)")
    play.add_argument("bag", type=Path)
    play.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1.0)")
    play.add_argument("--loop", action="store_true", help="start again at the end")
    play.add_argument("--clock", action="store_true", help="publish /clock from the bag's time (use_sim_time)")
    play.add_argument("--clock-hz", type=float, default=PLAY_CLOCK_HZ, metavar="HZ",
                      help="with --clock: /clock ticks per wall second between messages (default %(default)g)")
    play.add_argument("--topics", nargs="+", help="topics to play (default: all)")
    play.set_defaults(run=_lazy("..nodes.bag_player"))

    eth = s.add_parser("from-ethucy", help="an ETH-UCY scene file as a bag of crowd/tracks",
                       description="Stamps are the annotation times (frame id x 0.04 s) + 1000 s: ROS time 0 means "
                                   "unset to use_sim_time.")
    eth.add_argument("file", type=Path, help="ETH-UCY text file (frame, pedestrian, x, y per row)")
    eth.add_argument("--out", required=True, type=Path, help="bag folder to create")
    eth.add_argument("--rate-hz", type=float, help="resample to this rate (default: 2.5 Hz as annotated)")
    eth.add_argument("--storage", choices=sorted(STORAGES), default="mcap")
    eth.set_defaults(run=_lazy("..bags.from_ethucy"))

    conv = s.add_parser("convert", help="a bag's tracks as a dataset that train and eval --data read")
    conv.add_argument("bag", type=Path)
    conv.add_argument("--out", required=True, type=Path, help="dataset folder to create")
    conv.add_argument("--topic", help="the track topic (default: found by its type)")
    conv.add_argument("--stride", type=int, default=1, help="grid steps (0.4 s) between windows (default 1)")
    conv.add_argument("--quiet", action="store_true", help="no progress bar")
    conv.set_defaults(run=_lazy("..bags.convert"))

    ev = s.add_parser("eval", help="replay a bag through the predictor node's prediction path and score it")
    ev.add_argument("bag", type=Path)
    ev.add_argument("--model", required=True, help="model file or shipped model name")
    ev.add_argument("--json", required=True, type=Path, help="metrics JSON to write")
    ev.add_argument("--topic", help="the track topic (default: found by its type)")
    ev.add_argument("--plots", type=Path, help="folder for a picture of the forecasts (and effects)")
    ev.add_argument("--no-effects", action="store_true", help="forecasts only")
    ev.add_argument("--estimator", choices=EFFECT_ESTIMATORS, default="model", help=EFFECT_ESTIMATOR_HELP)
    ev.add_argument("--quiet", action="store_true", help="no progress bar")
    ev.set_defaults(run=_lazy("..bags.evaluate"))
