"""Running the command-line tool as a user would (a separate process, output captured), or its main() in
this process for the error cases, which fail before any work: a new interpreter costs seconds (torch)."""
import io
import os
import signal
import subprocess
import sys
import traceback
from contextlib import redirect_stderr, redirect_stdout


def run_cli(*args, timeout=300, env=None):
    full_env = dict(os.environ, **(env or {}))
    return subprocess.run([sys.executable, "-m", "causal_predict_ros", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=full_env)


def run_cli_here(*args) -> subprocess.CompletedProcess:
    """What run_cli returns, from the command line's main() called here: an exception it lets out becomes
    its traceback on stderr and exit status 1, as in its own process."""
    from causal_predict_ros.cli.main import main
    out, err = io.StringIO(), io.StringIO()
    sigterm = signal.getsignal(signal.SIGTERM)          # main() installs its own
    try:
        with redirect_stdout(out), redirect_stderr(err):
            try:
                status = main([str(a) for a in args])
            except SystemExit as e:                     # argparse's usage errors
                status = e.code if isinstance(e.code, int) else 1
            except Exception:
                traceback.print_exc()
                status = 1
    finally:
        signal.signal(signal.SIGTERM, sigterm)
    return subprocess.CompletedProcess(args, status, out.getvalue(), err.getvalue())
