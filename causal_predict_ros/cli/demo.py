"""``causal-predict demo``: both nodes as processes over loopback DDS, scored live.

The simulator node publishes a crowd with ground-truth effects, the predictor node forecasts it; this
command listens, prints a status line every few seconds and finally a summary (forecast ADE against
the simulator's later tracks beside constant velocity, online ACE against ground truth, latency), and
leaves in the output folder a bag of the run (rosbags), summary.json and summary.png.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import threading
import time
from pathlib import Path

from ..constants import DEFAULT_MODEL
from ..dds import loopback_env, node_command
from ..errors import DemoError, UsageError
from ..files import write_json
from ..sim.scenarios import SCENARIOS

FIRST_FORECAST_TIMEOUT = 120.0   # s: node start-up (torch import, model load, discovery) on a slow machine


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="run the simulator and predictor nodes and report live accuracy, causal "
                                    "error and latency")
    p.add_argument("--duration", type=float, default=60.0, help="seconds to run from the first forecast (default 60)")
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder (default out/demo)")
    p.add_argument("--scenario", default="open_area", choices=SCENARIOS)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--model", default=DEFAULT_MODEL, help="model file or shipped model name")
    p.add_argument("--rate-hz", type=float, default=10.0, help="track rate of the simulator (default 10)")
    p.add_argument("--status-every", type=float, default=5.0, help="seconds between status lines")
    p.add_argument("--no-effects", action="store_true", help="forecasts only (no causal effects)")
    p.add_argument("--json", type=Path, help="also write the summary here")
    p.set_defaults(run=cmd_demo)


def _node(module: str, env: dict, **params) -> subprocess.Popen:
    return subprocess.Popen(node_command(module, **params), env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


def _line(elapsed: float, s: dict) -> str:
    def m(v):
        return "-" if v is None else f"{v:.3f}"
    def ms(name):
        p50, p95 = s[f"{name}_p50_ms"], s[f"{name}_p95_ms"]
        return "-" if p50 is None else f"{p50:.0f}/{p95:.0f} ms"
    return (f"[{elapsed:5.1f} s] agents {s['agents']:3d} | forecasts {s['messages']['/crowd/forecasts']:4d} | "
            f"ADE {m(s['ade'])} m (CV {m(s['cv_ade'])}) over {s['scored']} | ACE {m(s['ace'])} m | "
            f"latency p50/p95 {ms('latency')}, effects {ms('effects_latency')}")


def cmd_demo(args) -> int:
    if args.duration <= 0 or args.status_every <= 0 or args.rate_hz <= 0:
        raise UsageError("--duration, --status-every and --rate-hz must be positive")
    env = loopback_env()
    os.environ.update(env)                  # before rclpy loads: this process joins the same domain
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosbags.rosbag2 import StoragePlugin, Writer

    from ..evaluation.plots import online_summary
    from ..nodes.demo_monitor import DemoMonitor

    args.out.mkdir(parents=True, exist_ok=True)
    # The bag is written in a hidden folder and moved into place only when the run succeeded.
    bag, staging = args.out / "bag", args.out / ".demo.partial"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    partial = staging / "bag"
    print(f"DDS on loopback (domain {env['ROS_DOMAIN_ID']}, {env['FASTRTPS_DEFAULT_PROFILES_FILE']})", flush=True)
    nodes = {"simulator_node": _node("simulator_node", env, scenario=args.scenario, seed=args.seed,
                                     rate_hz=float(args.rate_hz), ground_truth=not args.no_effects),
             "predictor_node": _node("predictor_node", env, model=args.model, effects=not args.no_effects)}
    rclpy.init()
    # MCAP (Jazzy's default storage); the writer is fed from the executor's thread.
    writer = Writer(partial, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    monitor = DemoMonitor(writer)
    executor = SingleThreadedExecutor()
    executor.add_node(monitor)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    start = time.monotonic()
    failed = None
    try:
        while monitor.status()["messages"]["/crowd/forecasts"] == 0:
            dead = [n for n, p in nodes.items() if p.poll() is not None]
            if dead:
                failed = f"{dead[0]} exited: {nodes[dead[0]].stderr.read().strip().splitlines()[-1:]}"
                break
            if time.monotonic() - start > FIRST_FORECAST_TIMEOUT:
                failed = f"no forecasts within {FIRST_FORECAST_TIMEOUT:.0f} s"
                break
            time.sleep(0.1)
        up = time.monotonic()
        if failed is None:
            print(f"nodes up after {up - start:.1f} s; running {args.duration:g} s", flush=True)
        # The duration counts from the first forecast: a slow start-up must not eat the run.
        next_status = up + args.status_every
        while failed is None and time.monotonic() - up < args.duration:
            time.sleep(0.1)
            if time.monotonic() >= next_status:
                print(_line(time.monotonic() - up, monitor.status()), flush=True)
                next_status += args.status_every
    finally:
        codes = {}
        for name, p in nodes.items():
            p.terminate()
            try:
                codes[name] = p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()
                codes[name] = p.wait()
        executor.shutdown()
        summary = monitor.status()
        with monitor.lock:
            pairs, scene = list(monitor.scorer.effect_pairs), monitor.last_scene
            latency = {"forecasts": [x * 1000 for x in monitor.latency],
                       "effects": [x * 1000 for x in monitor.effects_latency]}
            writer.close()
        monitor.destroy_node()
        rclpy.try_shutdown()
    if failed:
        shutil.rmtree(staging, ignore_errors=True)
        raise DemoError(failed)
    shutil.rmtree(bag, ignore_errors=True)
    partial.rename(bag)
    staging.rmdir()
    summary.update(scenario=args.scenario, seed=args.seed, model=args.model, duration_s=args.duration,
                   node_exit_codes=codes, bag=str(bag))
    write_json(args.out / "summary.json", summary)
    if args.json:
        write_json(args.json, summary)
    online_summary(summary, scene, pairs, latency, args.out / "summary.png",
                   title=f"causal-predict demo: {args.scenario}, {args.model}, {args.duration:g} s")
    print("summary:", json.dumps({k: summary[k] for k in ("scored", "ade", "fde", "cv_ade", "cv_fde", "ace",
                                                          "ace_nc", "ace_dc", "ace_ic", "latency_p50_ms",
                                                          "latency_p95_ms", "effects_latency_p50_ms",
                                                          "effects_latency_p95_ms")}, indent=1))
    print(f"bag: {bag}  plot: {args.out / 'summary.png'}")
    if any(codes.values()):
        raise DemoError(f"a node did not shut down cleanly: {codes}")
    return 0
