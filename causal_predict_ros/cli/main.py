"""``causal-predict``: the project's one command-line tool."""
from __future__ import annotations

import argparse
import signal
import sys
import threading

from ..errors import CausalPredictError
from . import bag, demo, ethucy, sim, train


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="causal-predict",
        description="Crowd simulation with counterfactual causal labels, causal forecasting and ROS 2 tools.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    sim.add_parser(sub)
    train.add_parsers(sub)
    demo.add_parser(sub)
    bag.add_parser(sub)
    ethucy.add_parser(sub)
    return parser


def _terminate(signum, frame) -> None:
    # SIGTERM ends a command as Ctrl-C does, through its cleanup: no temporary output is left behind.
    raise KeyboardInterrupt


def main(argv=None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    args = parser.parse_args(argv)
    args.command_line = " ".join(["causal-predict", *argv])     # what a model file records
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)
    try:
        return int(args.run(args) or 0)
    except KeyboardInterrupt:
        print("causal-predict: interrupted", file=sys.stderr)
        return 130
    except (CausalPredictError, OSError) as e:
        # Expected failures (bad options, files, configs; a file system that refuses) get one line;
        # anything else, a ValueError from numpy or torch included, is a bug and keeps its traceback.
        message = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"causal-predict: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
