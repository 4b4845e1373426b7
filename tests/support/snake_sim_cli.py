"""Runs the installed `snake-sim` console script, as a user runs it."""

import shutil
import subprocess
import sys
from pathlib import Path


def snake_sim_exe() -> str:
    exe = Path(sys.executable).parent / "snake-sim"
    found = str(exe) if exe.exists() else shutil.which("snake-sim")
    assert found, "snake-sim is not installed: run `pip install .` (README, Setup)"
    return found


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([snake_sim_exe(), *args], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


def refusal(out: subprocess.CompletedProcess[str]) -> str:
    """The one line a refused command printed; fails unless it exited 2 with exactly one line."""
    assert out.returncode == 2, (out.returncode, out.stderr)
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    return lines[0]
