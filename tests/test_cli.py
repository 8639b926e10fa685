"""The command line, run as a user runs it: the installed console script."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest

EXE = shutil.which("virtual-surfaces")


def run(*args: str) -> subprocess.CompletedProcess:
    cmd = [EXE, *args] if EXE else [sys.executable, "-m", "app", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def test_version():
    out = run("--version")
    assert out.returncode == 0
    assert out.stdout.startswith("virtual-surfaces ")


def test_help_lists_subcommands():
    out = run("--help")
    assert out.returncode == 0
    assert "check" in out.stdout


def test_check_reports_ranks_and_the_robot_invariant():
    out = run("check")
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert "rank 4 = dim Q" in text
    assert "rank 4 < dim Q = 5" in text
    assert "conserved: theta - psi_R + psi_L" in text
    assert "the report claims rank 5: NOT confirmed" in text


def test_check_with_parameters():
    out = run("check", "robot", "--param", "rho=0.5", "--param", "d=2")
    assert out.returncode == 0, out.stderr
    assert "theta - 0.25*psi_R + 0.25*psi_L" in out.stdout


@pytest.mark.parametrize(
    "args, message",
    [
        (["check", "--param", "rho=-1"], "rho='-1': must be a finite number > 0"),
        (["check", "--param", "mass=1"], "NAME one of"),
        (["check", "car"], "invalid choice"),
        (["nonsense"], "invalid choice"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args, message):
    out = run(*args)
    assert out.returncode == 2
    assert message in out.stderr
    assert "Traceback" not in out.stderr
