"""Each process's share of a core over a window of a running demo, with its nice value.

    .venv/bin/python docs/notebook/probes/cpu_share.py 40 20 & causal-predict demo --duration 60 ...

waits the first number of seconds, then samples /proc for the second and prints the ten busiest
processes (the children show as cp-effects and cp-prior).
"""
from __future__ import annotations

import os
import sys
import time


def snapshot() -> dict[str, tuple[str, int, int]]:
    out = {}
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            cmd = open(f"/proc/{pid}/cmdline", "rb").read().replace(b"\0", b" ").decode()[:140]
            fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
            out[pid] = (cmd, int(fields[11]) + int(fields[12]), int(fields[16]))
        except OSError:
            pass
    return out


def main() -> None:
    time.sleep(float(sys.argv[1]))
    before, t0 = snapshot(), time.time()
    time.sleep(float(sys.argv[2]))
    after, dt = snapshot(), time.time() - t0
    hz = os.sysconf("SC_CLK_TCK")
    rows = sorted((((after[p][1] - before[p][1]) / hz / dt * 100, after[p][2], after[p][0])
                   for p in after if p in before), reverse=True)
    for cpu, nice, cmd in rows[:10]:
        print(f"{cpu:6.1f}%  nice {nice:3d}  {cmd}")


if __name__ == "__main__":
    main()
