"""How many agents a scenario's live crowd starts with, over seeds: the count per seed of the layout that
`simulator_node` (sim/live.py) samples first, and the seeds that give the largest crowd.

    .venv/bin/python docs/notebook/probes/crowd_sizes.py density 2000
"""
import sys
from collections import Counter

import numpy as np

from causal_predict_ros.sim import scenarios


def main(scenario: str, seeds: int) -> None:
    sizes = {s: int(scenarios.sample_batch(scenario, 1, np.random.default_rng(s))[3].sum()) for s in range(seeds)}
    counts = Counter(sizes.values())
    print(f"{scenario}, seeds 0-{seeds - 1}: agents -> seeds", dict(sorted(counts.items())))
    largest = max(counts)
    print(f"largest crowd {largest} agents (the slot cap is {scenarios.MAX_AGENTS[scenario]}), seeds",
          [s for s, n in sizes.items() if n == largest][:10])


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
