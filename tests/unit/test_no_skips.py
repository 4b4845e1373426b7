"""The CI rule "nothing may skip" (tests/support/no_skips.py), serially and under pytest-xdist:
a planted suite with a skipped test, a skipped module, an xfail and a pass, run by pytest."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

PLANTED = {
    "test_planted.py": (
        "import pytest\n"
        "def test_skips():\n"
        "    pytest.skip('no frobnicator here')\n"
        "def test_passes():\n"
        "    pass\n"
        "@pytest.mark.xfail(reason='known', strict=True)\n"
        "def test_xfails():\n"
        "    assert False\n"),
    "test_planted_module.py": (
        "import pytest\n"
        "pytest.importorskip('no_such_module_of_the_snake')\n"
        "def test_never_runs():\n"
        "    pass\n"),
}


def run_planted(tmp_path: Path, ci: bool, workers: str) -> subprocess.CompletedProcess[str]:
    for name, text in PLANTED.items():
        (tmp_path / name).write_text(text, encoding="utf-8")
    (tmp_path / "pytest.ini").write_text("[pytest]\n", encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k not in ("CI", "PYTEST_ADDOPTS")}
    env["PYTHONPATH"] = str(ROOT)
    if ci:
        env["CI"] = "true"
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "tests.support.no_skips",
                           "-p", "no:cacheprovider", "-n", workers,
                           "--continue-on-collection-errors", str(tmp_path)],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
                          check=False)


def summary(out: str) -> dict[str, int]:
    """pytest's closing line as {outcome: count}."""
    last = out.strip().splitlines()[-1]
    return {word.rstrip("s"): int(n) for n, word in re.findall(r"(\d+) (\w+)", last)}


@pytest.mark.parametrize("workers", ["0", "2"])
def test_with_ci_set_a_skip_is_a_failure_that_names_the_reason(tmp_path: Path,
                                                              workers: str) -> None:
    done = run_planted(tmp_path, ci=True, workers=workers)
    out = done.stdout + done.stderr
    assert done.returncode == 1, out
    counts = summary(done.stdout)
    assert counts == {"failed": 1, "passed": 1, "xfailed": 1, "error": 1}, out
    assert "nothing may skip in CI: Skipped: no frobnicator here" in out, out
    assert re.search(r"nothing may skip in CI: .*no_such_module_of_the_snake", out), out


def test_without_ci_a_skip_stays_a_skip(tmp_path: Path) -> None:
    done = run_planted(tmp_path, ci=False, workers="2")
    assert done.returncode == 0, done.stdout + done.stderr
    assert summary(done.stdout) == {"passed": 1, "skipped": 2, "xfailed": 1}, done.stdout
