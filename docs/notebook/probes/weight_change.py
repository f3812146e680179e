"""How far fine-tuning moved a model's weights from the model it started from.

    .venv/bin/python docs/notebook/probes/weight_change.py models/synthetic_baseline.pt RUN/best.pt [...]

Prints, per model, the root of the summed squared differences of every weight over the root of the
summed squares of the starting model's (a relative distance in weight space).
"""
from __future__ import annotations

import sys

from causal_predict_ros.model import checkpoint


def main() -> None:
    start = checkpoint.load(sys.argv[1])[0].state_dict()
    for path in sys.argv[2:]:
        tuned = checkpoint.load(path)[0].state_dict()
        moved = sum(float(((tuned[k] - v) ** 2).sum()) for k, v in start.items()) ** 0.5
        size = sum(float((v ** 2).sum()) for v in start.values()) ** 0.5
        print(f"{path}: {moved / size:.4f}")


if __name__ == "__main__":
    main()
