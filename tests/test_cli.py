"""The posture-mj command line, run as a user would (subprocesses)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


def _cli(*args, check=True):
    proc = subprocess.run([sys.executable, "-m", "posture_mj.cli", *args],
                          capture_output=True, text=True, timeout=300)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def test_help_everywhere():
    for cmd in ([], ["models"], ["controllers"], ["simulate"], ["demo"], ["bench"]):
        out = _cli(*cmd, "--help").stdout
        assert "usage: posture-mj" in out


def test_lists():
    assert "dip_platform" in _cli("models").stdout
    assert "state_feedback" in _cli("controllers").stdout


def test_simulate_writes_trajectory_summary_and_png(tmp_path):
    out = tmp_path / "sim"
    _cli("simulate", "dip_platform", "--duration", "1", "--n-paths", "3", "--sigma-w", "0.4",
         "--seed", "2", "--out", str(out), "--quiet")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_paths"] == 3 and summary["seed"] == 2
    assert summary["columns"]["theta1"]["max_abs"] > 0
    assert (out / "trajectory.npz").stat().st_size > 0
    png = (out / "dip_platform.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000


def test_simulate_reports_paths_that_ended_early(tmp_path):
    """Destabilising gains: every path falls (the paper's criterion), the terminal says so and
    the summary counts them by kind."""
    out = tmp_path / "sim"
    proc = _cli("simulate", "dip_platform", "--duration", "5", "--n-paths", "3", "--out",
                str(out), "--controller-param", "gains=[[-950,-185,-175,-50],[-45,-60,-290,-26]]")
    assert "ended early: 3 path(s) (fell: 3;" in proc.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ended_early"] == {"fell": 3} and summary["n_completed"] == 0


@pytest.mark.parametrize("args, needle", [
    (["simulate", "nomodel"], "unknown model 'nomodel'; available: dip_platform"),
    (["simulate", "dip_platform", "--controller", "x"], "unknown controller 'x'; available: "),
    (["simulate", "dip_platform", "--n-paths", "0"], "n_paths"),
    (["simulate", "dip_platform", "--sample-rate", "7"], "does not divide"),
    (["simulate", "dip_platform", "--model-param", "mass=3"], "allowed: body_height"),
    (["simulate", "dip_platform", "--perturbation", "wobble"], "unknown perturbation"),
])
def test_bad_input_one_line_exit_2(tmp_path, args, needle):
    proc = _cli(*args, "--out", str(tmp_path / "o"), check=False)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], proc.stderr
    assert not (tmp_path / "o" / "trajectory.npz").exists()
