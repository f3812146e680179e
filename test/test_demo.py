"""`causal-predict demo`: both nodes as processes, scored live; a bag, a summary and a plot left behind."""
import json

from rosbags.rosbag2 import Reader

from helpers import run_cli


def test_demo_runs_both_nodes_and_leaves_a_bag_a_summary_and_a_plot(tmp_path):
    out = tmp_path / "demo"
    r = run_cli("demo", "--duration", "12", "--status-every", "3", "--out", out, timeout=400)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "agents" in r.stdout and "summary:" in r.stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["node_exit_codes"] == {"simulator_node": 0, "predictor_node": 0}
    assert s["scored"] > 0 and s["ade"] > 0 and s["cv_ade"] > 0
    assert s["effect_pairs"] > 0 and s["ace"] is not None and s["latency_p50_ms"] > 0
    assert (out / "summary.png").stat().st_size > 10_000
    with Reader(out / "bag") as bag:
        topics = {c.topic: c.msgcount for c in bag.connections}
    assert topics["/crowd/tracks"] > 0 and topics["/crowd/forecasts"] > 0
    assert topics["/crowd/causal_effects_gt"] > 0
    assert not (out / ".demo.partial").exists()


def test_demo_rejects_a_bad_duration(tmp_path):
    r = run_cli("demo", "--duration", "0", "--out", tmp_path / "d")
    assert r.returncode == 2 and "must be positive" in r.stderr
    assert not (tmp_path / "d").exists()
