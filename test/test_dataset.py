"""Sharded generation: determinism across workers and ranks, resume, statistics."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from causal_predict_ros.sim import dataset
from causal_predict_ros.sim.dataset import DatasetError, generate, load
from helpers import run_cli_here

STATS_KEYS = {"scenes", "agents_per_scene", "non_causal_per_scene", "direct_causal_per_scene",
              "indirect_causal_per_scene", "ambiguous_per_scene"}


def _same(a, b):
    for k in dataset.SHARD_KEYS:
        assert np.array_equal(a[k], b[k], equal_nan=True), k


def test_same_output_for_any_worker_count(tmp_path):
    one = generate("open_area", 7, 11, tmp_path / "one", workers=1, shard_size=3, progress=False)
    two = generate("open_area", 7, 11, tmp_path / "two", workers=2, shard_size=3, progress=False)
    _same(load(tmp_path / "one"), load(tmp_path / "two"))
    assert {k: v for k, v in one.items() if "time" not in k} == {k: v for k, v in two.items() if "time" not in k}
    assert STATS_KEYS <= set(json.loads((tmp_path / "one" / "stats.json").read_text()))
    assert one["scenes"] == 7 and len(load(tmp_path / "one")["present"]) == 7


def test_resume_writes_only_missing_shards_and_refuses_another_dataset(tmp_path):
    out = tmp_path / "d"
    generate("open_area", 6, 2, out, shard_size=3, progress=False)
    first = load(out)
    (out / dataset.shard_name(1)).unlink()
    kept = (out / dataset.shard_name(0)).stat().st_mtime_ns
    generate("open_area", 6, 2, out, shard_size=3, progress=False)
    assert (out / dataset.shard_name(0)).stat().st_mtime_ns == kept
    _same(first, load(out))
    with pytest.raises(DatasetError, match="different dataset"):
        generate("open_area", 6, 3, out, shard_size=3, progress=False)


def test_present_removal_dataset(tmp_path):
    generate("narrow_street", 2, 0, tmp_path, removal="present", shard_size=2, progress=False)
    data = load(tmp_path)
    cf_past = data["cf_trajectories"][:, :, :, :8]
    factual_past = np.broadcast_to(data["trajectories"][:, None, :, :8], cf_past.shape)
    same = np.isnan(cf_past) | (cf_past == factual_past)
    assert same.all()


def test_generate_cli_and_bad_options(tmp_path):
    r = run_cli_here("sim", "generate", "--scenario", "density", "--scenes", "2", "--seed", "1",
                     "--out", tmp_path / "d", "--json", tmp_path / "s.json", "--quiet")
    assert r.returncode == 0, r.stderr
    assert STATS_KEYS <= set(json.loads((tmp_path / "s.json").read_text()))
    r = run_cli_here("sim", "generate", "--scenario", "density", "--scenes", "0", "--seed", "1",
                     "--out", tmp_path / "e")
    assert r.returncode != 0 and "Traceback" not in r.stderr and "--scenes" in r.stderr


def test_torchrun_two_ranks_split_the_shards(tmp_path):
    pytest.importorskip("torch.distributed")
    args = ["sim", "generate", "--scenario", "open_area", "--scenes", "6", "--seed", "5", "--shard-size", "2",
            "--quiet"]
    env = dict(os.environ, GLOO_SOCKET_IFNAME="lo", OMP_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
                        "-m", "causal_predict_ros", *args, "--out", str(tmp_path / "ddp")],
                       capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    generate("open_area", 6, 5, tmp_path / "single", shard_size=2, progress=False)
    _same(load(tmp_path / "ddp"), load(tmp_path / "single"))
    assert (tmp_path / "ddp" / "stats.json").exists()
