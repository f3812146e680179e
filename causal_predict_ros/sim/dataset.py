"""Sharded, labelled datasets of simulated scenes (``causal-predict sim generate``).

A dataset is a folder: ``manifest.json`` (what was asked for), ``shard_NNNNN.npz`` files and, once
every shard exists, ``stats.json``. Shard k depends only on (seed, scenario, k, shard size, removal),
so the output is the same whatever the number of worker processes or torchrun ranks, and an
interrupted run resumes by skipping the shards already written.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..constants import AMBIGUOUS, DIRECT_CAUSAL, EGO, INDIRECT_CAUSAL, N_FRAMES, NO_LABEL, NON_CAUSAL, OBS_FRAMES
from ..errors import DatasetError
from ..files import read_npz, write_json, write_npz
from . import filters
from .engine import Crowd, rollout
from .labels import REMOVALS, label
from .params import SimParams
from .scenarios import SCENARIOS, sample_batch

FORMAT_VERSION = 1
SHARD_SIZE = 250
SHARD_KEYS = ("positions", "velocities", "goals", "present", "leader", "trajectories", "neighbors",
              "cf_trajectories", "effects", "direct", "category")
# What every dataset holds; a converted bag holds no simulator state, and labels only when it recorded them.
REQUIRED_KEYS = ("present", "trajectories")
# A converted bag's shards hold windows, each with the agents complete enough to be an ego ("complete");
# they are loaded as one scene per (window, complete agent), see scenes_of_windows.
WINDOW_KEY = "complete"
SLOT_AXES = {"neighbors": (3,), "cf_trajectories": (2,), "effects": (2,), "direct": (2,), "category": (2,)}


def shard_name(k: int) -> str:
    return f"shard_{k:05d}.npz"


def shard_rng(seed: int, scenario: str, shard: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, SCENARIOS.index(scenario), shard]))


def generate_shard(scenario: str, seed: int, shard: int, n_scenes: int, removal: str = "start",
                   params: SimParams = SimParams(), on_scenes=None) -> dict:
    """Sample, simulate, filter and label scenes until n_scenes pass the filters."""
    rng = shard_rng(seed, scenario, shard)
    parts, tried = [], 0
    accepted = 0
    while accepted < n_scenes:
        want = n_scenes - accepted
        pos, vel, goal, present, leader = sample_batch(scenario, int(want * 2 + 4), rng)
        crowd = Crowd.from_arrays(pos, vel, goal, present, leader)
        traj, nbrs = rollout(crowd.copy(), N_FRAMES, params)
        keep = np.flatnonzero(filters.smooth(traj, present) & filters.interesting(traj))[:want]
        tried += int(keep[-1]) + 1 if keep.size == want else len(pos)
        if keep.size == 0:
            continue
        lab = label(crowd.take(keep), params, removal, factual=(traj[keep], nbrs[keep]))
        parts.append(dict(positions=pos[keep], velocities=vel[keep], goals=goal[keep], present=present[keep],
                          leader=leader[keep], trajectories=lab.trajectories.astype(np.float32),
                          neighbors=lab.neighbors, cf_trajectories=lab.cf_trajectories.astype(np.float32),
                          effects=lab.effects.astype(np.float32), direct=lab.direct, category=lab.category))
        accepted += keep.size
        if on_scenes is not None:
            on_scenes(int(keep.size))
    out = {k: np.concatenate([p[k] for p in parts]) for k in SHARD_KEYS}
    out["candidates"] = np.array(tried)
    return out


def ego_counts(category: np.ndarray, present: np.ndarray) -> dict:
    """Per-scene counts of the ego's neighbours in each category, ego excluded."""
    ego = category[:, EGO, :]
    others = present.copy()
    others[:, EGO] = False
    return {name: ((ego == code) & others).sum(1) for name, code in
            (("non_causal", NON_CAUSAL), ("ambiguous", AMBIGUOUS), ("direct_causal", DIRECT_CAUSAL),
             ("indirect_causal", INDIRECT_CAUSAL))}


def dataset_stats(out: Path, manifest: dict) -> dict:
    counts: dict[str, list[np.ndarray]] = {k: [] for k in ("non_causal", "ambiguous", "direct_causal",
                                                           "indirect_causal")}
    agents, candidates = [], 0
    for k in range(manifest["shards"]):
        with np.load(out / shard_name(k)) as z:
            for name, c in ego_counts(z["category"], z["present"]).items():
                counts[name].append(c)
            agents.append(z["present"].sum(1))
            candidates += int(z["candidates"])
    scenes = int(sum(len(a) for a in agents))
    stats = {"scenes": scenes, "agents_per_scene": float(np.concatenate(agents).mean())}
    for name, c in counts.items():
        stats[f"{name}_per_scene"] = float(np.concatenate(c).mean())
    stats.update(scenario=manifest["scenario"], seed=manifest["seed"], removal=manifest["removal"],
                 acceptance_rate=scenes / max(candidates, 1))
    return stats


def plan(scenario: str, n_scenes: int, seed: int, removal: str, shard_size: int,
         params: SimParams) -> dict:
    if scenario not in SCENARIOS:
        raise DatasetError(f"unknown scenario {scenario!r}; choose one of {', '.join(SCENARIOS)}")
    if removal not in REMOVALS:
        raise DatasetError(f"unknown removal {removal!r}; choose one of {', '.join(REMOVALS)}")
    if n_scenes < 1 or shard_size < 1:
        raise DatasetError("--scenes and --shard-size must be positive")
    return {"format_version": FORMAT_VERSION, "scenario": scenario, "scenes": n_scenes, "seed": seed,
            "removal": removal, "shard_size": shard_size, "shards": math.ceil(n_scenes / shard_size),
            "frames": N_FRAMES, "params": asdict(params)}


def open_output(out: Path, manifest: dict) -> None:
    """Create the folder, or check that an existing one holds this very dataset (resume)."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "manifest.json"
    if path.exists():
        try:
            existing = json.loads(path.read_text())
        except json.JSONDecodeError as e:
            raise DatasetError(f"{path} is not valid JSON ({e})") from None
        if existing != manifest:
            diff = sorted(k for k in manifest if existing.get(k) != manifest[k])
            raise DatasetError(f"{out} holds a different dataset (differs in: {', '.join(diff)}); "
                               "choose another --out")
    else:
        write_json(path, manifest)


def _shard_job(args):
    out, manifest, k, params = args
    n = min(manifest["shard_size"], manifest["scenes"] - k * manifest["shard_size"])
    arrays = generate_shard(manifest["scenario"], manifest["seed"], k, n, manifest["removal"], params)
    write_npz(out / shard_name(k), arrays)
    return n


def _init_worker():
    import numba
    numba.set_num_threads(1)   # one process per core; no nested thread pools


def generate(scenario: str, n_scenes: int, seed: int, out: Path, workers: int = 1, removal: str = "start",
             shard_size: int = SHARD_SIZE, params: SimParams = SimParams(), rank: int = 0, world: int = 1,
             progress: bool = True, barrier=None) -> dict | None:
    """Write the dataset; returns stats on rank 0 (None on other ranks)."""
    out = Path(out)
    manifest = plan(scenario, n_scenes, seed, removal, shard_size, params)
    if rank == 0:
        open_output(out, manifest)
    if barrier is not None:
        barrier()
    if rank != 0:
        open_output(out, manifest)
    mine = [k for k in range(manifest["shards"]) if k % world == rank and not (out / shard_name(k)).exists()]
    todo = sum(min(shard_size, n_scenes - k * shard_size) for k in mine)
    start = time.time()
    from tqdm import tqdm
    bar = tqdm(total=todo, unit="scene", disable=not progress, desc=f"{scenario} (rank {rank})" if world > 1
               else scenario)
    jobs = [(out, manifest, k, params) for k in mine]
    if workers > 1 and len(jobs) > 1:
        import multiprocessing as mp
        with mp.get_context("spawn").Pool(workers, initializer=_init_worker) as pool:
            for n in pool.imap_unordered(_shard_job, jobs):
                bar.update(n)
    else:
        for job in jobs:
            bar.update(_shard_job(job))
    bar.close()
    if barrier is not None:
        barrier()
    if rank != 0:
        return None
    missing = [k for k in range(manifest["shards"]) if not (out / shard_name(k)).exists()]
    if missing:
        raise DatasetError(f"{len(missing)} shards missing after generation (first: {shard_name(missing[0])})")
    stats = dataset_stats(out, manifest)
    stats["wall_time_s_this_run"] = round(time.time() - start, 2)
    write_json(out / "stats.json", stats)
    return stats


def load(path: Path, one_per_window: bool = False, max_agents: int | None = None) -> dict:
    """All shards of a dataset folder, concatenated (or one shard file). ``one_per_window``: a windows
    dataset gives one scene per window (its first complete agent the ego) instead of one per complete
    agent; what the prediction loss sees is the same, every agent being a target in its scene.
    ``max_agents``: see scenes_of_windows (a cut crowd is not quite the same: an agent at the edge of
    a cut scene lacks some of its neighbours, and an agent in several scenes is a target in each)."""
    path = Path(path)
    files = [path] if path.is_file() else sorted(path.glob("shard_*.npz"))
    if not files:
        raise DatasetError(f"{path}: no dataset here (expected shard_*.npz files or a .npz shard)")
    parts = []
    for f in files:
        arrays = read_npz(f, DatasetError, "a dataset shard")
        missing = [k for k in REQUIRED_KEYS if k not in arrays]
        if missing:
            raise DatasetError(f"{f}: not a dataset shard (no {', '.join(missing)})")
        if WINDOW_KEY in arrays:
            arrays = scenes_of_windows(arrays, one_per_window, max_agents)
        parts.append({k: arrays[k] for k in SHARD_KEYS if k in arrays})
    keys = [k for k in SHARD_KEYS if k in parts[0]]
    if any(sorted(p) != sorted(keys) for p in parts):
        raise DatasetError(f"{path}: shards disagree on the arrays they hold")
    N = max(p["present"].shape[1] for p in parts)
    return {k: np.concatenate([_pad_slots(k, p[k], N) for p in parts]) for k in keys}


def scenes_of_windows(windows: dict, one_per_window: bool = False, max_agents: int | None = None) -> dict:
    """A shard of windows (W, n) as scenes, one per (window, complete agent) (or per window, its first
    complete agent): that agent in slot 0, the window's other agents after it in their order, and the
    effect matrices reordered alike (``ids`` and ``stamp``, when the windows have them, say which agents
    and window each scene came from). ``max_agents`` (with ``one_per_window``): a window with more
    observed agents becomes several scenes, each a complete agent not yet in one and its nearest
    observed agents at the last observed frame, until every complete agent is in a scene."""
    w, ego = np.nonzero(windows[WINDOW_KEY])
    n = windows["present"].shape[1]
    if one_per_window:
        w, first = np.unique(w, return_index=True)
        ego = ego[first]
    slot = np.arange(n)[None]
    e = ego[:, None]
    order = np.where(slot == 0, e, np.where(slot <= e, slot - 1, slot))      # (S, n): window slot of each
    if one_per_window and max_agents is not None and (windows["present"].sum(1) > max_agents).any():
        w, order = _cut_crowds(windows, w, order, max_agents)
    scenes = {key: _take(windows[key][w[:, None], np.maximum(order, 0)], order >= 0, key)
              for key in ("trajectories", "present", "ids") if key in windows}
    if "stamp" in windows:
        scenes["stamp"] = windows["stamp"][w]
    both = (order >= 0)[:, :, None] & (order >= 0)[:, None, :]
    for key in ("effects", "category"):
        if key in windows:
            o = np.maximum(order, 0)
            scenes[key] = _take(windows[key][w[:, None, None], o[:, :, None], o[:, None, :]], both, key)
    if "category" in scenes:
        scenes["direct"] = scenes["category"] == DIRECT_CAUSAL
    return scenes


# How each array marks an empty agent slot (NaN for the rest).
EMPTY = {"present": False, "neighbors": False, "direct": False, "complete": False, "leader": -1, "ids": -1,
         "category": NO_LABEL}


def _take(a: np.ndarray, used: np.ndarray, key: str) -> np.ndarray:
    """``a`` with the slots not ``used`` (order -1: no agent) emptied."""
    if used.all():
        return a
    fill = EMPTY.get(key, np.nan)
    return np.where(used.reshape(used.shape + (1,) * (a.ndim - used.ndim)), a, np.array(fill, a.dtype))


def _cut_crowds(windows: dict, w: np.ndarray, order: np.ndarray, max_agents: int):
    """Scenes of at most ``max_agents`` slots (see scenes_of_windows): (window of each, slot order with
    -1 for an empty slot)."""
    traj, present, complete = windows["trajectories"], windows["present"], windows[WINDOW_KEY]
    past = traj[:, :, :OBS_FRAMES]
    seen = np.isfinite(past[..., 0])
    last_seen = OBS_FRAMES - 1 - np.argmax(seen[:, :, ::-1], axis=2)
    last = np.take_along_axis(past, last_seen[..., None, None], 2)[:, :, 0]       # (W, n, 2)
    rows, orders = [], []
    for r, o in zip(w, order):
        if present[r].sum() <= max_agents:
            rows.append(r)
            orders.append(o)
            continue
        observed = np.flatnonzero(present[r])
        todo = complete[r].copy()
        while todo.any():
            ego = int(np.argmax(todo))
            d = np.linalg.norm(last[r, observed] - last[r, ego], axis=-1)
            members = observed[np.argsort(d, kind="stable")[:max_agents]]
            todo[members] = False
            rows.append(r)
            orders.append(np.r_[ego, np.sort(members[members != ego])])
    width = max(len(o) for o in orders)
    out = np.full((len(orders), width), -1, np.int64)
    for k, o in enumerate(orders):
        out[k, :len(o)] = o
    return np.array(rows, np.int64), out


def _pad_slots(key: str, a: np.ndarray, n: int) -> np.ndarray:
    """A shard's array widened to n agent slots (a converted bag's shards differ in crowd size): the new
    slots are empty (NaN, False, -1 or NO_LABEL, as each array marks an absent agent)."""
    have = a.shape[1]
    if have == n:
        return a
    fill = EMPTY.get(key, np.nan)
    pad = [(0, 0)] * a.ndim
    pad[1] = (0, n - have)
    for axis in SLOT_AXES.get(key, ()):      # the matrices [s, i, j] are slot x slot
        pad[axis] = (0, n - have)
    return np.pad(a, pad, constant_values=fill)
