"""The DDS environment every process of ours runs in: Fast DDS kept on loopback (docs/interfaces.md, "DDS on loopback").

Fast DDS 2.14 reads its XML profile from FASTRTPS_DEFAULT_PROFILES_FILE; config/fastdds_loopback.xml
binds everything to 127.0.0.1 (test/test_nodes.py checks the sockets of a running node).
"""
from __future__ import annotations

import os
import random
import sys
from pathlib import Path

PROFILE_NAME = "fastdds_loopback.xml"


def profile_path() -> Path:
    """The shipped loopback profile: the source tree's config/, else the installed share/ folder."""
    for base in (Path(__file__).resolve().parents[1] / "config",
                 Path(sys.prefix) / "share" / "causal_predict_ros" / "config"):
        if (base / PROFILE_NAME).is_file():
            return base / PROFILE_NAME
    raise FileNotFoundError(f"{PROFILE_NAME} not found in the source tree or {sys.prefix}/share")


def loopback_env(domain_id: int | None = None, base: dict | None = None) -> dict:
    """An environment for ROS processes: Fast DDS, the loopback profile, a (random) domain id."""
    env = dict(os.environ if base is None else base)
    env.update(RMW_IMPLEMENTATION="rmw_fastrtps_cpp", FASTRTPS_DEFAULT_PROFILES_FILE=str(profile_path()),
               ROS_DOMAIN_ID=str(random.randint(1, 101) if domain_id is None else domain_id))
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


def node_command(module: str, remap: dict | None = None, params_file=None, **params) -> list[str]:
    """The argv that runs one of our nodes (``simulator_node``, ``predictor_node``) in this Python, with
    a ROS parameters file (``--params-file``), parameters (``-p name:=value``) and topic remappings
    (``-r old:=new``)."""
    args = [sys.executable, "-m", f"causal_predict_ros.nodes.{module}", "--ros-args"]
    if params_file is not None:
        args += ["--params-file", str(params_file)]
    for old, new in (remap or {}).items():
        args += ["-r", f"{old}:={new}"]
    for k, v in params.items():
        args += ["-p", f"{k}:={str(v).lower() if isinstance(v, bool) else v}"]
    return args
