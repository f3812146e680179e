"""Speed and memory of ``bag convert`` and ``bag eval`` on long bags, against a bare rosbags read.

A simulated crowd (``density``, about 30 agents) is written as tracks at 10 Hz for 5 and 10 minutes.
For each bag, in this one run:
- reference: every message of the track topic read and deserialised with rosbags (AnyReader), nothing
  else, in the same process as the conversion it is compared with, alternating with it ``--repeats``
  times (this machine's timings vary by tens of percent from run to run: the best of each is compared);
- ``bag convert`` of the same bag (windows of 8 + 12 steps, stride 1) as a function call, modules
  already imported as for the reference; and once as a command in a fresh process: its wall time and
  the peak resident size of the process and of its reading process, so that the 5- and 10-minute bags
  show whether memory grows with the bag's length;
- ``bag eval`` (forecasts only: no ground truth in these bags), in a fresh process: bag seconds per wall
  second.

    .venv/bin/python bench/bench_bags.py [--minutes 5 10] [--repeats 5] [--out docs/benchmarks/bags.json]
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_labels import machine
from causal_predict_ros.bags import bagio
from causal_predict_ros.constants import FRAME_DT
from causal_predict_ros.io import crowd, table
from causal_predict_ros.sim.live import LiveCrowd

RATE_HZ = 10.0


def write_crowd_bag(path: Path, minutes: float, scenario: str = "density", truth: bool = False) -> int:
    """Tracks of a live simulated crowd (and, with ``truth``, its true effects every 0.4 s, as
    simulator_node publishes them); returns the largest number of agents in a frame."""
    live = LiveCrowd(scenario, 0, tick=1.0 / RATE_HZ, warmup=30.0)
    tick_ns = int(round(live.tick * 1e9))
    most = 0
    with bagio.write_bag(path) as writer:
        conn = writer.add_connection(bagio.TRACKS_TOPIC, bagio.POINTCLOUD2, typestore=bagio.jazzy())
        gt = writer.add_connection(bagio.GROUND_TRUTH_TOPIC, bagio.POINTCLOUD2, typestore=bagio.jazzy()) \
            if truth else None
        for tick in range(int(minutes * 60 * RATE_HZ)):
            live.step()
            stamp = bagio.TIME_OFFSET_NS + (tick + 1) * tick_ns
            ids, pos, vel = live.tracks()
            most = max(most, len(ids))
            writer.write(conn, stamp, bagio.cloud_cdr(table.TRACKS, crowd.tracks_columns(ids, pos, vel), stamp))
            if gt is not None and tick % round(FRAME_DT * RATE_HZ) == 0:
                g = live.snapshot().ground_truth()
                columns = crowd.effect_columns(g.ids, g.positions, g.effects, g.category)
                writer.write(gt, stamp, bagio.cloud_cdr(table.EFFECTS, columns, stamp))
    return most


def bare_read(path: Path) -> float:
    t = time.perf_counter()
    with bagio.open_bag(path) as reader:
        for _ in bagio.messages(reader, [c for c in reader.connections if c.topic == bagio.TRACKS_TOPIC]):
            pass
    return time.perf_counter() - t


def timed_command(args: list[str]) -> tuple[float, float, float]:
    """Wall seconds, peak resident MB of the process and of its largest child (convert's reading process)
    for one ``causal-predict`` command in a fresh process."""
    code = ("import resource, sys, time; from causal_predict_ros.cli.main import main; t = time.perf_counter(); "
            "rc = main(sys.argv[1:]); print(time.perf_counter() - t, "
            "resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, "
            "resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024); sys.exit(rc)")
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, check=True)
    seconds, mb, child_mb = out.stdout.split()[-3:]
    return float(seconds), float(mb), float(child_mb)


def convert_against_read(bag: Path, repeats: int) -> tuple[list[float], list[float]]:
    """Seconds of a bare read and of a conversion of ``bag``, alternating, in this process."""
    from causal_predict_ros.bags.convert import convert
    reads, converts = [], []
    for k in range(repeats):
        reads.append(bare_read(bag))
        out = bag.parent / f"{bag.name}_warm_{k}"
        t = time.perf_counter()
        convert(bag, out, progress=False)
        converts.append(time.perf_counter() - t)
        shutil.rmtree(out)
    return reads, converts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, nargs="+", default=[5.0, 10.0])
    ap.add_argument("--out", type=Path, default=Path("docs/benchmarks/bags.json"))
    ap.add_argument("--repeats", type=int, default=5, help="alternations of read and convert per bag")
    ap.add_argument("--truth-minutes", type=float, default=2.0, help="length of the bag with ground truth, "
                    "whose eval also runs the removal pass at every labelled frame")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for minutes in args.minutes:
            bag = Path(tmp) / f"crowd_{minutes:g}min"
            most = write_crowd_bag(bag, minutes)
            reads, converts = convert_against_read(bag, args.repeats)
            command_s, convert_mb, reader_mb = timed_command(["bag", "convert", str(bag), "--out",
                                                              str(bag) + "_data", "--quiet"])
            eval_s, eval_mb, _ = timed_command(["bag", "eval", str(bag), "--model", "synthetic_ranking_present",
                                                "--json", str(bag) + "_eval.json", "--quiet"])
            ev = json.loads(Path(str(bag) + "_eval.json").read_text())
            stats = json.loads((Path(str(bag) + "_data") / "stats.json").read_text())
            rows.append({"minutes": minutes, "most_agents": most, "messages": int(minutes * 60 * RATE_HZ),
                         "bare_read_s": [round(x, 3) for x in reads], "convert_s": [round(x, 3) for x in converts],
                         "convert_over_bare_read": round(min(converts) / min(reads), 2),
                         "convert_command_s": round(command_s, 2), "convert_peak_mb": round(convert_mb),
                         "convert_reader_peak_mb": round(reader_mb),
                         "windows": stats["windows"], "scenes": stats["scenes"],
                         "eval_s": round(eval_s, 2), "eval_peak_mb": round(eval_mb),
                         "eval_faster_than_real_time": round(ev["faster_than_real_time"], 1),
                         "eval_forecast_p50_ms": round(ev["forecast_p50_ms"], 1), "eval_scored": ev["scored"]})
            print(rows[-1], flush=True)
        bag = Path(tmp) / "crowd_with_truth"
        most = write_crowd_bag(bag, args.truth_minutes, truth=True)
        eval_s, eval_mb, _ = timed_command(["bag", "eval", str(bag), "--model", "synthetic_ranking_present",
                                            "--json", str(bag) + "_eval.json", "--quiet"])
        ev = json.loads(Path(str(bag) + "_eval.json").read_text())
        with_truth = {"minutes": args.truth_minutes, "most_agents": most, "eval_s": round(eval_s, 2),
                      "eval_peak_mb": round(eval_mb),
                      "eval_faster_than_real_time": round(ev["faster_than_real_time"], 1),
                      "eval_forecast_p50_ms": round(ev["forecast_p50_ms"], 1),
                      "eval_effects_p50_ms": round(ev["effects_p50_ms"], 1), "effect_pairs": ev["effect_pairs"],
                      "ace": ev["ace"]}
        print(with_truth, flush=True)
    args.out.write_text(json.dumps({"machine": machine(), "rows": rows, "with_ground_truth": with_truth},
                                   indent=2) + "\n")


if __name__ == "__main__":
    main()
