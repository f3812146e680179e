"""Which tracks frames of a demo bag got no forecast, how many of them came before the first one, and how
many agents the tracks frames hold (least / median / most).

    .venv/bin/python docs/notebook/probes/demo_gaps.py OUT/bag [OUT2/bag ...]

(`causal-predict demo --out OUT` records the bag.) Frames are matched by header stamp.
"""
from __future__ import annotations

import sys

import numpy as np

from causal_predict_ros.bags import bagio
from causal_predict_ros.io.crowd import to_sec


def main() -> None:
    for bag in sys.argv[1:]:
        stamps: dict[str, list[float]] = {}
        agents = []
        with bagio.open_bag(bag) as reader:
            for connection, _, msg in bagio.messages(reader, reader.connections):
                stamps.setdefault(connection.topic, []).append(to_sec(msg.header.stamp))
                if connection.topic == "/crowd/tracks":
                    agents.append(msg.width * msg.height)       # a row per agent
        forecast = {round(t, 3) for t in stamps["/crowd/forecasts"]}
        missing = [t for t in stamps["/crowd/tracks"] if round(t, 3) not in forecast]
        first = min(stamps["/crowd/forecasts"])
        print(f"{bag}: {len(stamps['/crowd/tracks'])} tracks frames, {len(forecast)} forecast, {len(missing)} "
              f"without, {sum(t < first for t in missing)} of them before the first forecast; agents "
              f"{min(agents)} / {np.median(agents):.0f} / {max(agents)}")


if __name__ == "__main__":
    main()
