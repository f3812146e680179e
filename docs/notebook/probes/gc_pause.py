"""Probe: how long one full collection of Python's cyclic garbage collector holds the interpreter lock in
a process that has loaded what predictor_node loads (rclpy, its messages, torch, the default model),
before and after ``gc.freeze()``; the least and the most of ``--repeats`` collections each.

    .venv/bin/python docs/notebook/probes/gc_pause.py [--repeats 5]
"""
import argparse
import gc
import json
import platform
import time


def full_collections(repeats: int) -> dict:
    ms = []
    for _ in range(repeats):
        t = time.perf_counter()
        gc.collect()
        ms.append((time.perf_counter() - t) * 1000)
    return {"min_ms": round(min(ms), 2), "max_ms": round(max(ms), 2), "tracked_objects": len(gc.get_objects())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    import rclpy  # noqa: F401
    import sensor_msgs.msg  # noqa: F401
    import visualization_msgs.msg  # noqa: F401

    from causal_predict_ros.constants import DEFAULT_MODEL
    from causal_predict_ros.model.predictor import Predictor
    predictor = Predictor.load(DEFAULT_MODEL)
    out = {"machine": platform.processor() or platform.machine(), "model": DEFAULT_MODEL,
           "before_freeze": full_collections(args.repeats)}
    gc.freeze()
    out["after_freeze"] = full_collections(args.repeats)
    out["frozen_objects"] = gc.get_freeze_count()
    del predictor
    print(json.dumps(out))


if __name__ == "__main__":
    main()
