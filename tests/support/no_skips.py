"""The CI rule "nothing may skip", as pytest hooks (tests/conftest.py registers them).

With `CI` set, a skipped test or module (no rclpy, no AVR toolchain) is reported as a failure
naming the reason, so a CI without them cannot pass. The hooks run where the test runs: in each
pytest-xdist worker, whose reports the controller then counts as they are.
"""

from __future__ import annotations

import os
from collections.abc import Generator
from typing import Any

import pytest


def no_skips() -> bool:
    return bool(os.environ.get("CI"))


def _skip_to_failure(report: Any) -> None:
    """Turn a skip report into a failure that says what was missing."""
    reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
    report.outcome = "failed"
    report.longrepr = f"skipped with CI set, and nothing may skip in CI: {reason}"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]
                              ) -> Generator[None, Any, None]:
    outcome = yield
    report = outcome.get_result()
    if no_skips() and report.skipped and not hasattr(report, "wasxfail"):
        _skip_to_failure(report)


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector: pytest.Collector) -> Generator[None, Any, None]:
    outcome = yield
    report = outcome.get_result()
    if no_skips() and report.skipped:
        _skip_to_failure(report)
