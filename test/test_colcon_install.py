"""A regular colcon install (copied, not --symlink-install) runs on its own: its predictor_node, started
from a directory outside the source tree with nothing but the install's setup script, loads the default
model from the install's share/ folder and publishes forecasts and effects for a tracks stream.

The install is a fresh `colcon build` of a copy of this tree into a temporary workspace (about a second);
the node and the probe meet over Fast DDS on loopback (causal_predict_ros.dds.loopback_env) on a domain
of their own, and every wait is for something to happen, with a deadline that fails the test.
"""
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from causal_predict_ros.dds import loopback_env

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "causal_predict_ros"
COLCON = Path(sys.executable).with_name("colcon")   # colcon from PyPI, beside this venv's python (Makefile: colcon)
START_WAIT = 180.0   # s: the node imports torch and starts its effects process, on a loaded 2-core machine


def _copy_ignore(folder, names):
    """What a package build does not need, and what must not leak into it (a dev checkout's egg-info)."""
    skip = shutil.ignore_patterns(".venv", ".git", "build", "install", "log", "data", "datasets", "runs", "out",
                                  "*.egg-info", "__pycache__", ".pytest_cache", "docs", "bench", "test", "bags")
    return skip(folder, names) if Path(folder) == ROOT else shutil.ignore_patterns("__pycache__")(folder, names)


@pytest.fixture(scope="module")
def install(tmp_path_factory):
    """install/ of a regular (copying) colcon build of this package in a fresh workspace."""
    if not COLCON.exists():
        pytest.skip(f"colcon is not installed beside {sys.executable} (the Makefile's `colcon` target needs it)")
    if shutil.which("bash") is None:
        pytest.skip("bash is needed to source the install's setup.bash")
    ws = tmp_path_factory.mktemp("ws")
    shutil.copytree(ROOT, ws / "src" / PACKAGE, ignore=_copy_ignore)
    r = subprocess.run([str(COLCON), "--log-base", str(ws / "log"), "build", "--base-paths", str(ws / "src"),
                        "--build-base", str(ws / "build"), "--install-base", str(ws / "install")],
                       cwd=ws, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return ws / "install"


def _in_install(install: Path, *argv) -> list[str]:
    """argv run as a user of the install would: `. install/setup.bash`, nothing else sourced."""
    return ["bash", "-c", '. "$0/setup.bash" && exec "$@"', str(install), *map(str, argv)]


def _elsewhere(tmp_path: Path) -> Path:
    cwd = tmp_path / "elsewhere"
    cwd.mkdir(exist_ok=True)
    assert ROOT not in cwd.resolve().parents
    return cwd


def test_the_install_is_a_copy_with_its_models(install):
    prefix = install / PACKAGE
    package = next((prefix / "lib").glob(f"python*/site-packages/{PACKAGE}"))
    models = prefix / "share" / PACKAGE / "models"
    shipped = sorted(p.name for p in (ROOT / "models").glob("*.pt"))
    assert shipped and sorted(p.name for p in models.glob("*.pt")) == shipped
    copied = [package, *package.rglob("*"), *models.iterdir()]
    assert not [p for p in copied if p.is_symlink()], "a symlink install: the test needs a copied one"


@pytest.fixture(scope="module")
def installed(install, tmp_path_factory):
    """What the installed copy itself reports, run from outside the source tree with the install's environment:
    where the package was imported from, its DEFAULT_MODEL, and where resolve_model finds that model."""
    code = ("import json, causal_predict_ros\n"
            "from causal_predict_ros.model.predictor import resolve_model\n"
            "from causal_predict_ros.nodes.predictor_node import DEFAULT_MODEL\n"
            "print(json.dumps({'package': causal_predict_ros.__file__, 'default': DEFAULT_MODEL,\n"
            "                  'model': str(resolve_model(DEFAULT_MODEL).resolve())}))")
    r = subprocess.run(_in_install(install, sys.executable, "-c", code), cwd=_elsewhere(tmp_path_factory.mktemp("cwd")),
                       env=loopback_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_the_installed_copy_resolves_the_default_model_in_its_share_folder(install, installed):
    prefix = (install / PACKAGE).resolve()
    assert prefix in Path(installed["package"]).parents, f"imported {installed['package']}, not the installed copy"
    assert Path(installed["model"]) == prefix / "share" / PACKAGE / "models" / f"{installed['default']}.pt"
    assert Path(installed["model"]).is_file()


def _cloud(stamp, ids, pos):
    from sensor_msgs.msg import PointCloud2, PointField
    from std_msgs.msg import Header

    from causal_predict_ros.io import crowd, table
    from causal_predict_ros.nodes.common import to_time
    cols = crowd.tracks_columns(ids, pos, np.zeros((len(ids), 2)))
    return table.to_message(table.pack(table.TRACKS, cols), PointCloud2, PointField,
                            Header(stamp=to_time(stamp), frame_id="map"))


def test_the_installed_predictor_node_serves_with_its_default_model(install, installed, tmp_path, monkeypatch):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import PointCloud2

    from causal_predict_ros.io import table
    from causal_predict_ros.nodes.common import to_sec

    env = loopback_env()
    # This process joins the node's DDS domain on the same loopback profile, in a context of its own
    # (other test modules' probes use the default context and their own domain).
    for key in ("RMW_IMPLEMENTATION", "FASTRTPS_DEFAULT_PROFILES_FILE"):
        monkeypatch.setenv(key, env[key])
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    node_log = tmp_path / "predictor_node.log"
    executable = install / PACKAGE / "lib" / PACKAGE / "predictor_node"     # what `ros2 run` starts
    with open(node_log, "w") as log:
        proc = subprocess.Popen(_in_install(install, executable), cwd=_elsewhere(tmp_path), env=env,
                                stdout=log, stderr=subprocess.STDOUT, text=True)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("install_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    heard = {"/crowd/forecasts": [], "/crowd/causal_effects": []}
    for topic, got in heard.items():
        node.create_subscription(PointCloud2, topic, got.append, 10)
    pub = node.create_publisher(PointCloud2, "/crowd/tracks", 10)
    sent = {}
    try:
        deadline = time.monotonic() + START_WAIT
        t = 9000.0
        ours = lambda m: round(to_sec(m.header.stamp), 6) in sent   # noqa: E731 (not another test run's)
        while not all(any(map(ours, got)) for got in heard.values()):
            assert proc.poll() is None, f"predictor_node exited {proc.returncode}:\n{node_log.read_text()[-3000:]}"
            assert time.monotonic() < deadline, f"no forecasts and effects in {START_WAIT:.0f} s:\n" + \
                node_log.read_text()[-3000:]
            t += 0.1
            ids = np.arange(1, 5)
            pub.publish(_cloud(t, ids, np.stack([ids * 2.0 + t, np.full(4, 0.5 * t)], -1)))
            sent[round(t, 6)] = set(ids.tolist())
            pace = time.monotonic() + 0.1                          # a sensor's pace, not a wait for a result
            while time.monotonic() < pace:
                executor.spin_once(timeout_sec=max(0.0, pace - time.monotonic()))
        forecast = next(filter(ours, reversed(heard["/crowd/forecasts"])))     # the stamp of tracks we sent
        stamp = round(to_sec(forecast.header.stamp), 6)
        c = table.unpack(forecast, table.FORECASTS)
        assert set(c["id"]) == sent[stamp] and set(c["step"]) == set(range(1, 13))
        assert np.isfinite(c["x"]).all() and np.isfinite(c["y"]).all()
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        if proc.poll() is None:
            proc.terminate()
        try:
            code = proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            raise
    out = node_log.read_text()
    assert code == 0, out[-3000:]                                  # clean shutdown on SIGTERM
    # The node logs the model parameter it loaded at start: the installed copy's default (resolved in share/,
    # the test above; the node would have exited with "no such model file" otherwise).
    assert f"model {installed['default']}," in out, out[-3000:]
