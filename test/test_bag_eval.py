"""bag info and bag eval on the shipped sample bags, and their bad input."""
import json
from pathlib import Path

import pytest

from helpers import run_cli, run_cli_here

BAGS = Path(__file__).resolve().parents[1] / "bags"


def test_info_finds_the_track_topic_and_its_agents(tmp_path):
    r = run_cli("bag", "info", BAGS / "sim_open_area", "--json", tmp_path / "info.json")
    assert r.returncode == 0, r.stderr
    info = json.loads((tmp_path / "info.json").read_text())
    topics = {t["topic"]: t for t in info["topics"]}
    assert set(topics) == {"/crowd/tracks", "/crowd/causal_effects_gt"}
    assert info["track_topic"] == "/crowd/tracks" and info["track_format"] == "sensor_msgs/msg/PointCloud2"
    assert info["agents"] > 0 and info["storage"] == "mcap" and info["duration_s"] > 30
    assert "/crowd/tracks" in r.stdout and str(topics["/crowd/tracks"]["messages"]) in r.stdout


def test_eval_of_a_simulated_bag_scores_forecasts_and_effects(tmp_path):
    r = run_cli_here("bag", "eval", BAGS / "sim_open_area", "--model", "synthetic_ranking_present", "--json",
                     tmp_path / "eval.json", "--plots", tmp_path / "plots", "--quiet")
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "eval.json").read_text())
    assert m["scored"] > 100 and m["effect_pairs"] > 100
    for key in ("ade", "fde", "cv_ade", "cv_fde", "ace", "ace_nc", "ace_dc"):
        assert m[key] is not None and m[key] > 0, key
    assert (tmp_path / "plots" / "bag_eval.png").stat().st_size > 10_000


def test_eval_of_real_pedestrians_has_no_causal_error(tmp_path):
    r = run_cli_here("bag", "eval", BAGS / "zara1_test", "--model", "synthetic_ranking", "--json", tmp_path / "e.json",
                     "--quiet")
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "e.json").read_text())
    assert m["scored"] > 100 and m["ace"] is None and m["effect_pairs"] == 0


@pytest.mark.parametrize("command", ["info", "eval"])
@pytest.mark.parametrize("case", ["missing", "not_a_bag"])
def test_bad_bags_are_one_line(tmp_path, command, case):
    bag = tmp_path / "bag"
    if case == "not_a_bag":
        bag.mkdir()
        (bag / "notes.txt").write_text("hello")
    extra = ["--model", "synthetic_ranking", "--json", tmp_path / "e.json"] if command == "eval" else []
    r = run_cli_here("bag", command, bag, *extra)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "e.json").exists()
