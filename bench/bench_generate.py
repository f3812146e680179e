"""Wall time and peak memory of generating a labelled dataset with the command users run.

Runs ``causal-predict sim generate`` as a child process into a fresh folder and samples the resident
memory of its whole process tree (the parent and its worker processes, summed) every 0.2 s.

    .venv/bin/python bench/bench_generate.py --scenes 20000 --workers 2 --out docs/benchmarks/generate.json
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


def tree_rss_mb(pid: int) -> float:
    """Resident memory of a process and all its descendants, MB."""
    children: dict[int, list[int]] = {}
    rss: dict[int, int] = {}
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            fields = dict(line.split(":", 1) for line in status.read_text().splitlines() if ":" in line)
        except OSError:
            continue
        p = int(status.parent.name)
        children.setdefault(int(fields["PPid"]), []).append(p)
        rss[p] = int(fields.get("VmRSS", "0 kB").split()[0])
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        total += rss.get(p, 0)
        todo.extend(children.get(p, []))
    return total / 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="open_area")
    ap.add_argument("--scenes", type=int, default=20000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("docs/benchmarks/generate.json"))
    args = ap.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="bench_generate_"))
    cli = Path(sys.executable).with_name("causal-predict")
    cmd = [str(cli), "sim", "generate", "--scenario", args.scenario, "--scenes", str(args.scenes), "--seed",
           str(args.seed), "--workers", str(args.workers), "--out", str(folder / "data"), "--quiet"]
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    peak = 0.0
    while proc.poll() is None:
        peak = max(peak, tree_rss_mb(proc.pid))
        time.sleep(0.2)
    wall = time.perf_counter() - start
    stats = json.loads(proc.stdout.read().strip().splitlines()[-1]) if proc.returncode == 0 else None
    size_mb = sum(f.stat().st_size for f in (folder / "data").glob("*")) / 2 ** 20
    shutil.rmtree(folder)
    if proc.returncode != 0:
        raise SystemExit(f"generation failed with exit code {proc.returncode}")
    result = {"command": " ".join(["causal-predict"] + cmd[1:-3] + ["--out", "DIR"]),
              "wall_time_s": round(wall, 1), "peak_memory_mb_process_tree": round(peak, 1),
              "dataset_size_mb": round(size_mb, 1), "stats": stats, "machine": machine()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: v for k, v in result.items() if k != "stats"}, indent=2))


if __name__ == "__main__":
    main()
