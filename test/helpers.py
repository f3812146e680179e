"""Running the command-line tool as a user would: a separate process, output captured."""
import os
import subprocess
import sys


def run_cli(*args, timeout=300, env=None):
    full_env = dict(os.environ, **(env or {}))
    return subprocess.run([sys.executable, "-m", "causal_predict_ros", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=full_env)
