"""``causal-predict sim {run,generate,show}``."""
from __future__ import annotations

import json
from pathlib import Path

from .. import distributed
from ..constants import FRAME_DT, N_FRAMES
from ..errors import UsageError
from ..files import write_json, write_npz
from ..sim import dataset
from ..sim.engine import Crowd, rollout
from ..sim.labels import REMOVALS
from ..sim.params import SimParams
from ..sim.scenarios import SCENARIOS
from ..sim.scenes_io import load_scenes


def add_parser(sub) -> None:
    p = sub.add_parser("sim", help="simulate crowds, generate labelled datasets, draw scenes")
    s = p.add_subparsers(dest="sim_command", metavar="SIM_COMMAND", required=True)

    run = s.add_parser("run", help="simulate given scenes",
                       description="Simulate scenes from an .npz file (positions, velocities, goals, present, "
                                   "optional leader) and write trajectories and neighbour sets.")
    run.add_argument("--input", required=True, type=Path, help="scenes .npz")
    run.add_argument("--output", required=True, type=Path, help="output .npz (trajectories, neighbors)")
    run.add_argument("--frames", type=int, default=N_FRAMES,
                     help=f"sampled frames, {FRAME_DT:g} s apart (default {N_FRAMES})")
    run.add_argument("--no-visibility", action="store_true",
                     help="plain RVO2 neighbours (no field of view, no visibility window)")
    run.set_defaults(run=cmd_run)

    gen = s.add_parser("generate", help="write a sharded, labelled dataset",
                       description="Sample scenes of a scenario, simulate them, keep those that pass the filters "
                                   "and label every neighbour's causal effect by counterfactual re-simulation. "
                                   "Resumable; under torchrun each rank takes its own shards.")
    gen.add_argument("--scenario", required=True, choices=SCENARIOS)
    gen.add_argument("--scenes", required=True, type=int)
    gen.add_argument("--seed", required=True, type=int)
    gen.add_argument("--out", required=True, type=Path, help="dataset folder")
    gen.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    gen.add_argument("--removal", choices=REMOVALS, default="start",
                     help="when the counterfactual agent is removed: at the start (paper) or at the last "
                          "observed frame (default start)")
    gen.add_argument("--shard-size", type=int, default=dataset.SHARD_SIZE,
                     help=f"scenes per shard (default {dataset.SHARD_SIZE}); part of the dataset's identity")
    gen.add_argument("--json", type=Path, help="also write the statistics here")
    gen.add_argument("--quiet", action="store_true", help="no progress bar")
    gen.set_defaults(run=cmd_generate)

    show = s.add_parser("show", help="draw labelled scenes to a PNG")
    show.add_argument("data", type=Path, help="dataset folder or shard .npz")
    show.add_argument("--out", required=True, type=Path, help="PNG to write")
    show.add_argument("--scenes", default="0,1,2,3,4,5", help="comma-separated scene indices")
    show.add_argument("--ego", type=int, default=0, help="agent slot drawn as the ego (default 0)")
    show.add_argument("--columns", type=int, default=3)
    show.set_defaults(run=cmd_show)


def cmd_run(args) -> int:
    if args.frames < 1:
        raise UsageError("--frames must be at least 1")
    scenes = load_scenes(args.input)
    crowd = Crowd.from_arrays(scenes["positions"], scenes["velocities"], scenes["goals"], scenes["present"],
                              scenes["leader"])
    traj, nbrs = rollout(crowd, args.frames, SimParams(visibility=not args.no_visibility))
    write_npz(args.output, {"trajectories": traj, "neighbors": nbrs})
    print(f"wrote {args.output}: {traj.shape[0]} scenes, {int(scenes['present'].sum())} agents, "
          f"{args.frames} frames")
    return 0


def cmd_generate(args) -> int:
    if args.workers < 1:
        raise UsageError("--workers must be at least 1")
    rank, world = distributed.init()
    try:
        stats = dataset.generate(args.scenario, args.scenes, args.seed, args.out, workers=args.workers,
                                 removal=args.removal, shard_size=args.shard_size, rank=rank, world=world,
                                 progress=not args.quiet, barrier=distributed.barrier if world > 1 else None)
    finally:
        distributed.shutdown(world)
    if stats is not None:
        if args.json:
            write_json(args.json, stats)
        print(json.dumps(stats))
    return 0


def cmd_show(args) -> int:
    from ..sim.render import render
    data = dataset.load(args.data)
    try:
        scenes = [int(s) for s in args.scenes.split(",") if s.strip()]
    except ValueError:          # int()'s refusal
        raise UsageError(f"--scenes must be comma-separated integers, not {args.scenes!r}") from None
    n = len(data["present"])
    bad = [s for s in scenes if not 0 <= s < n]
    if bad or not scenes:
        raise UsageError(f"scene indices must lie in 0..{n - 1}" + (f" (got {bad[0]})" if bad else ""))
    if not 0 <= args.ego < data["present"].shape[1]:
        raise UsageError(f"--ego must lie in 0..{data['present'].shape[1] - 1}")
    out = render(data, scenes, args.out, columns=args.columns, ego=args.ego, title=str(args.data))
    print(f"wrote {out}")
    return 0
