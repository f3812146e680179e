"""Rebuild the sample bags in bags/: zara1_test (an ETH-UCY test scene) and sim_open_area (a simulated crowd
with its true causal effects). No ROS install is needed.

    .venv/bin/python tools/make_sample_bags.py [--ethucy ../shared/data/ethucy] [--only zara1_test|sim_open_area]

Each bag is written beside its folder and swapped in when complete; the folder's README.md is kept.
"""
from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from causal_predict_ros.bags import bagio
from causal_predict_ros.cli.main import main as cli
from causal_predict_ros.constants import FRAME_DT
from causal_predict_ros.errors import CausalPredictError
from causal_predict_ros.io import crowd, table
from causal_predict_ros.sim.live import LiveCrowd

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / "bags"
ZARA1 = Path("zara1/test/crowds_zara01.txt")     # inside the ETH-UCY folder

# simulator_node's parameter defaults (its module needs rclpy, so they are restated here).
SCENARIO, SEED, RATE_HZ, WARMUP = "open_area", 0, 10.0, 30.0
GT_PERIOD = FRAME_DT     # the node labels one present every 0.4 s of simulated time
SIM_SECONDS = 45.0


def make_zara1(out: Path, ethucy: Path) -> None:
    # The same command bags/zara1_test/README.md gives, through the command line's own entry point.
    code = cli(["bag", "from-ethucy", str(ethucy / ZARA1), "--out", str(out)])
    if code:
        raise SystemExit(code)


def make_sim(out: Path, ethucy: Path) -> None:
    """simulator_node's loop with publish_clock, run as fast as it goes: tracks every tick, ground truth of the
    present every GT_PERIOD, each stamped with the tick's simulated time (+ the offset). Unlike the node, no
    labelling is ever skipped for lack of time."""
    live = LiveCrowd(SCENARIO, SEED, tick=1.0 / RATE_HZ, warmup=WARMUP)
    gt_every = max(1, int(round(GT_PERIOD / live.tick)))
    tick_ns = int(round(live.tick * 1e9))
    with bagio.write_bag(out) as writer:
        tracks = writer.add_connection(bagio.TRACKS_TOPIC, bagio.POINTCLOUD2, typestore=bagio.jazzy())
        truth = writer.add_connection(bagio.GROUND_TRUTH_TOPIC, bagio.POINTCLOUD2, typestore=bagio.jazzy())
        for tick in range(int(round(SIM_SECONDS / live.tick))):
            live.step()
            stamp = bagio.TIME_OFFSET_NS + (tick + 1) * tick_ns     # the node's clock reads one tick after a step
            writer.write(tracks, stamp, bagio.cloud_cdr(table.TRACKS, crowd.tracks_columns(*live.tracks()), stamp))
            if tick % gt_every == 0:
                gt = live.snapshot().ground_truth()
                columns = crowd.effect_columns(gt.ids, gt.positions, gt.effects, gt.category)
                writer.write(truth, stamp, bagio.cloud_cdr(table.EFFECTS, columns, stamp))
    print(f"{out}: {SIM_SECONDS:g} s of {SCENARIO} (seed {SEED}, warmup {WARMUP:g} s), {live.replaced} walkers "
          f"replaced", file=sys.stderr)


SAMPLES = {"zara1_test": make_zara1, "sim_open_area": make_sim}


def rebuild(name: str, ethucy: Path) -> None:
    final, new, old = BAGS / name, BAGS / f".{name}.new", BAGS / f".{name}.old"
    shutil.rmtree(new, ignore_errors=True)        # left by an interrupted run
    shutil.rmtree(old, ignore_errors=True)
    SAMPLES[name](new, ethucy)
    if (final / "README.md").is_file():
        shutil.copy2(final / "README.md", new / "README.md")
    if final.exists():
        final.rename(old)
    new.rename(final)
    shutil.rmtree(old, ignore_errors=True)
    size = sum(f.stat().st_size for f in final.iterdir() if f.name != "README.md")
    print(f"bags/{name}: {size / 1e6:.2f} MB", file=sys.stderr)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ethucy", type=Path, default=ROOT.parent / "shared" / "data" / "ethucy",
                        help="the ETH-UCY folder (default ../shared/data/ethucy beside the repository)")
    parser.add_argument("--only", choices=sorted(SAMPLES), action="append", help="rebuild only this bag")
    args = parser.parse_args(argv)
    names = args.only or list(SAMPLES)
    if "zara1_test" in names and not (args.ethucy / ZARA1).is_file():
        parser.error(f"{args.ethucy / ZARA1} not found: pass --ethucy, or --only sim_open_area")
    try:
        for name in names:
            rebuild(name, args.ethucy)
    except CausalPredictError as e:
        print(f"make_sample_bags: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
