"""One `snake-virtual-uno` process (snake_control.hardware.virtual_uno) for the tests: the
firmware in simavr on a pty, its stdout and stderr collected. No ROS."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
START_TIMEOUT_S = 120.0  # a first run may build the firmware and the harness


class VirtualUno:
    """One `python -m snake_control.hardware.virtual_uno` process, stdout and stderr collected."""

    def __init__(self, cwd: Path, *args: str) -> None:
        env = dict(os.environ, PYTHONPATH=str(REPO))
        self.proc = subprocess.Popen([sys.executable, "-m", "snake_control.hardware.virtual_uno",
                                      *args], cwd=cwd, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        self.out: list[str] = []
        self.err: list[str] = []
        self._readers = [threading.Thread(target=self._drain, args=(s, b), daemon=True)
                         for s, b in ((self.proc.stdout, self.out), (self.proc.stderr, self.err))]
        for r in self._readers:
            r.start()

    @staticmethod
    def _drain(stream: object, into: list[str]) -> None:
        for line in stream:  # type: ignore[attr-defined]
            into.append(line)

    def first_line(self) -> str:
        deadline = time.monotonic() + START_TIMEOUT_S
        while not self.out:
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(f"no first line; exit {self.proc.poll()}:\n{self.stderr()}")
            time.sleep(0.05)
        return self.out[0]

    def stderr(self) -> str:
        return "".join(self.err)

    def harness_pid(self) -> int:
        match = re.search(r"harness pid (\d+)", self.stderr())
        assert match, self.stderr()
        return int(match.group(1))

    def stop(self, sig: int = signal.SIGTERM) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            code = self.proc.wait(20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
        for r in self._readers:
            r.join(5)
        return code

    def pty(self) -> str:
        """The pty's path: the first line of stdout."""
        return self.first_line().strip()
