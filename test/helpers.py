"""Running the command-line tool as a user would (a separate process, output captured), or its main() in
this process (run_cli_here: trainings, evaluations and error cases on tiny data, where a new interpreter's
imports, torch's seconds, would be most of the time). A child process that a command forks in this
process (the bag reader) writes to the test's real stderr, not to the captured one: the tests that
check what a command prints on error run it in its own process."""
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
    import torch

    from causal_predict_ros.cli.main import main
    out, err = io.StringIO(), io.StringIO()
    # main() installs its own SIGTERM handler, sets torch's thread count and seeds it, and `bag eval`
    # sets an environment variable for oneDNN: none of that outlives the call, so that no test (nor a
    # process a later test starts) depends on which ran before it.
    sigterm, threads, rng = signal.getsignal(signal.SIGTERM), torch.get_num_threads(), torch.get_rng_state()
    environ = dict(os.environ)
    try:
        with redirect_stdout(out), redirect_stderr(err):
            try:
                status = main([str(a) for a in args])
            except SystemExit as e:                     # argparse's usage errors
                status = 0 if e.code is None else e.code if isinstance(e.code, int) else 1
            except Exception:
                traceback.print_exc()
                status = 1
    finally:
        os.environ.clear()
        os.environ.update(environ)
        signal.signal(signal.SIGTERM, sigterm)
        torch.set_num_threads(threads)
        torch.set_rng_state(rng)
    return subprocess.CompletedProcess(args, status, out.getvalue(), err.getvalue())


def train_here(tmp_path, out: str, cfg: dict) -> subprocess.CompletedProcess:
    """``causal-predict train`` on config ``cfg`` (written to tmp_path/out.json) into tmp_path/out, here."""
    import json
    path = tmp_path / f"{out}.json"
    path.write_text(json.dumps(cfg))
    return run_cli_here("train", "--config", path, "--out", tmp_path / out, "--quiet")
