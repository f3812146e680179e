"""Share of a py-spy raw profile's samples whose stack passes through each named function.

    py-spy record -p PID -d 15 -r 50 -f raw -o node.txt      # e.g. the predictor node of a running demo
    .venv/bin/python docs/notebook/probes/stack_share.py node.txt PredictorNode.link_markers_of ...
"""
from __future__ import annotations

import sys


def main() -> None:
    path, names = sys.argv[1], sys.argv[2:]
    total, hits = 0, dict.fromkeys(names, 0)
    for line in open(path):
        stack, count = line.rsplit(" ", 1)
        total += int(count)
        frames = [f.split(" (")[0] for f in stack.split(";")]
        for name in names:
            hits[name] += int(count) if name in frames else 0
    for name, n in hits.items():
        print(f"{100 * n / max(total, 1):5.1f}%  {name}")
    print(f"{total} samples (idle threads included)")


if __name__ == "__main__":
    main()
