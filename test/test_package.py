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
                                                             "out", "*.egg-info", "__pycache__"))
    ws = tmp_path / "ws"
    r = subprocess.run([str(colcon), "--log-base", "log", "build"], cwd=ws, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    share = ws / "install" / "causal_predict_ros" / "share"
    assert (share / "causal_predict_ros" / "package.xml").exists()
    assert (share / "ament_index" / "resource_index" / "packages" / "causal_predict_ros").exists()
    assert (ws / "install" / "causal_predict_ros" / "lib" / "causal_predict_ros" / "causal-predict").exists()


def test_core_imports_no_rclpy():
    code = ("import sys, causal_predict_ros.sim.dataset, causal_predict_ros.sim.render, causal_predict_ros.cli.main;"
            "print('rclpy' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "False"
