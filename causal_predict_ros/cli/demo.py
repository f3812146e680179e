"""``causal-predict demo``: for now, a simulated, labelled crowd drawn to a picture."""
from __future__ import annotations

import json
from pathlib import Path

from ..sim import dataset
from ..sim.render import render


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="simulate and label a few crowds, draw them, print their statistics")
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder (default out/demo)")
    p.add_argument("--scenario", default="open_area", choices=dataset.SCENARIOS)
    p.add_argument("--scenes", type=int, default=6)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(run=cmd_demo)


def cmd_demo(args) -> int:
    data_dir = args.out / f"{args.scenario}_seed{args.seed}"
    stats = dataset.generate(args.scenario, args.scenes, args.seed, data_dir, shard_size=args.scenes)
    png = render(dataset.load(data_dir), range(min(args.scenes, 6)), args.out / "scenes.png",
                 title=f"{args.scenario}, seed {args.seed}: ego (black) and neighbours by causal category")
    print(json.dumps(stats, indent=2))
    print(f"picture: {png}")
    return 0
