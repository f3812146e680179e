"""How many agents each tracks frame of a bag holds: frames, and the least, median and most agents.

    .venv/bin/python docs/notebook/probes/bag_agent_counts.py OUT/bag [OUT2/bag ...]
"""
import sys

import numpy as np

from causal_predict_ros.bags import bagio, formats


def main() -> None:
    for path in sys.argv[1:]:
        counts = []
        with bagio.open_bag(path) as reader:
            tracks = [c for c in reader.connections if c.topic == "/crowd/tracks"]
            for c, _, msg in bagio.messages(reader, tracks):
                _, ids, _ = formats.read_frame(c.msgtype, msg)
                counts.append(len(ids))
        n = np.array(counts)
        print(f"{path}: {len(n)} tracks frames, agents {n.min()} / {np.median(n):.0f} / {n.max()}"
              " (least / median / most)")


if __name__ == "__main__":
    main()
