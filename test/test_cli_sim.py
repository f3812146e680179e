"""``causal-predict sim run`` and ``sim show`` as a user runs them, bad input included."""
import numpy as np
import pytest

from helpers import run_cli_here


def _scenes(path, **override):
    pos = np.array([[[-2.0, 0.0], [2.0, 0.2], [0.0, 0.0]]])
    arrays = dict(positions=pos, velocities=np.zeros_like(pos), goals=-pos,
                  present=np.array([[True, True, False]]), leader=np.full((1, 3), -1, np.int64))
    arrays.update(override)
    np.savez(path, **{k: v for k, v in arrays.items() if v is not None})
    return path


def test_run_writes_trajectories_and_neighbours(tmp_path):
    out = tmp_path / "out.npz"
    r = run_cli_here("sim", "run", "--input", _scenes(tmp_path / "in.npz"), "--output", out)
    assert r.returncode == 0, r.stderr
    with np.load(out) as z:
        assert z["trajectories"].shape == (1, 3, 20, 2)
        assert z["neighbors"].shape == (1, 3, 20, 3) and z["neighbors"].dtype == bool
        assert np.isnan(z["trajectories"][0, 2]).all() and np.isfinite(z["trajectories"][0, :2]).all()
        assert z["neighbors"][0, 0, 0, 1]


def test_no_visibility_flag(tmp_path):
    # Agent 1 stands behind agent 0: with visibility it is no neighbour of agent 0, without it is.
    pos = np.array([[[0.0, 0.0], [-2.0, 0.0]]])
    path = _scenes(tmp_path / "in.npz", positions=pos, velocities=np.array([[[1.0, 0], [0, 0]]]),
                   goals=np.array([[[9.0, 0], [-2.0, 0]]]), present=np.ones((1, 2), bool), leader=None)
    for flag, expected in (([], False), (["--no-visibility"], True)):
        r = run_cli_here("sim", "run", "--input", path, "--output", tmp_path / "o.npz", "--frames", "1", *flag)
        assert r.returncode == 0, r.stderr
        with np.load(tmp_path / "o.npz") as z:
            assert bool(z["neighbors"][0, 0, 0, 1]) is expected


BAD = {
    "missing key": dict(goals=None),
    "wrong shape": dict(velocities=np.zeros((1, 2, 2))),
    "nan position": dict(positions=np.array([[[np.nan, 0.0], [4.0, 0.2], [0.0, 0.0]]])),
    "no agents": dict(present=np.zeros((1, 3), bool)),
    "present not bool": dict(present=np.ones((1, 3))),
    "bad leader": dict(leader=np.array([[2, -1, -1]])),
}


@pytest.mark.parametrize("case", list(BAD) + ["not an npz", "missing file"])
def test_bad_input_one_line_error_no_output(tmp_path, case):
    path = tmp_path / "in.npz"
    if case == "not an npz":
        path.write_text("positions,velocities\n1,2\n")
    elif case != "missing file":
        _scenes(path, **BAD[case])
    out = tmp_path / "out.npz"
    r = run_cli_here("sim", "run", "--input", path, "--output", out)
    assert r.returncode != 0
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("causal-predict: error:"), r.stderr
    assert not out.exists()
    assert list(tmp_path.iterdir()) == ([path] if path.exists() else [])


def test_show_draws_a_png(tmp_path):
    r = run_cli_here("sim", "generate", "--scenario", "open_area", "--scenes", "3", "--seed", "0",
                     "--out", tmp_path / "d", "--quiet")
    assert r.returncode == 0, r.stderr
    png = tmp_path / "s.png"
    r = run_cli_here("sim", "show", tmp_path / "d", "--out", png, "--scenes", "0,2")
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    r = run_cli_here("sim", "show", tmp_path / "d", "--out", tmp_path / "t.png", "--scenes", "7")
    assert r.returncode != 0 and "0..2" in r.stderr and not (tmp_path / "t.png").exists()
