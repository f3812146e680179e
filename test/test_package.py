"""The package as ROS users build it, and the core/ROS layering."""
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_package_xml_is_format_3_ament_python():
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == "causal_predict_ros"
    assert root.find("export/build_type").text == "ament_python"
    assert (ROOT / "resource" / "causal_predict_ros").exists()


def test_colcon_build_in_a_workspace(tmp_path):
    colcon = Path(sys.executable).with_name("colcon")
    if not colcon.exists():
        pytest.skip("colcon is not installed in this environment")
    src = tmp_path / "ws" / "src" / "causal_predict_ros"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".venv", ".git", "build", "install", "log", "data",
                                                             "runs", "out", "*.egg-info", "__pycache__"))
    ws = tmp_path / "ws"
    r = subprocess.run([str(colcon), "--log-base", "log", "build"], cwd=ws, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    share = ws / "install" / "causal_predict_ros" / "share"
    assert (share / "causal_predict_ros" / "package.xml").exists()
    assert (share / "ament_index" / "resource_index" / "packages" / "causal_predict_ros").exists()
    lib = ws / "install" / "causal_predict_ros" / "lib" / "causal_predict_ros"
    for executable in ("causal-predict", "simulator_node", "predictor_node"):     # ros2 run targets
        assert (lib / executable).exists(), executable
    assert (share / "causal_predict_ros" / "config" / "fastdds_loopback.xml").exists()
    assert (share / "causal_predict_ros" / "launch" / "demo.launch.py").exists()


def test_core_imports_no_rclpy():
    core = ["sim.dataset", "sim.render", "sim.live", "sim.visibility", "model.predictor", "train.loop",
            "evaluation.metrics", "evaluation.online", "evaluation.plots", "io.table", "io.crowd",
            "tracking.history", "tracking.online", "dds", "cli.main"]
    code = ("import sys; " + "; ".join(f"import causal_predict_ros.{m}" for m in core) +
            "; print('rclpy' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "False"


def test_node_module_imports_no_torch():
    # The node's child processes begin by importing the module that started the node (multiprocessing's
    # spawn): with torch in it, the prior process (which runs no model) held a third of the node's memory.
    code = "import sys; import causal_predict_ros.nodes.predictor_node; print('torch' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "False"


def test_parameter_files_name_only_declared_parameters():
    import re

    import yaml
    for node in ("simulator", "predictor"):
        source = (ROOT / "causal_predict_ros" / "nodes" / f"{node}_node.py").read_text()
        declared = set(re.findall(r'common\.declare\(\s*self,\s*"(\w+)"', source))
        params = yaml.safe_load((ROOT / "config" / f"{node}.yaml").read_text())[f"{node}_node"]["ros__parameters"]
        assert set(params) <= declared, set(params) - declared
    compile((ROOT / "launch" / "demo.launch.py").read_text(), "demo.launch.py", "exec")
    assert yaml.safe_load((ROOT / "config" / "crowd.rviz").read_text())["Visualization Manager"]["Global Options"]
