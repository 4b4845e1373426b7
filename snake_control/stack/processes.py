"""Process supervision: the stack's nodes as child processes of the program that launches them
(bringup, the campaign), stopped by their pids.

Each child runs in its own session (`start_new_session`: a terminal's Ctrl-C reaches the
program alone, which then stops the children in order) and gets SIGTERM if the program dies
(snake_control.stack.child). Nothing runs in Python between fork and exec. The kernel ties the
parent-death signal to the thread that forked, so children are started from the program's main
thread, which lives as long as the program does.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from collections import deque

#: Lines of a child's stderr kept for the report when it exits early.
STDERR_TAIL_LINES = 20


def child_argv(name: str, args: list[str]) -> list[str]:
    """The command line of executable `name` as a supervised child of this process."""
    return [sys.executable, "-m", "snake_control.stack.child", str(os.getpid()), name, *args]


class Child:
    """One node process of the stack; its stderr is passed through, the last lines kept."""

    def __init__(self, name: str, args: list[str], env: dict[str, str]) -> None:
        self.name = name
        self.popen = subprocess.Popen(child_argv(name, args), env=env, start_new_session=True,
                                      stderr=subprocess.PIPE)
        self.tail: deque[str] = deque(maxlen=STDERR_TAIL_LINES)
        self._reader = threading.Thread(target=self._pass_stderr, daemon=True)
        self._reader.start()

    @property
    def pid(self) -> int:
        return int(self.popen.pid)

    def _pass_stderr(self) -> None:
        assert self.popen.stderr is not None
        for raw in self.popen.stderr:
            line = raw.decode(errors="replace")
            self.tail.append(line.rstrip("\n"))
            sys.stderr.write(line)
            sys.stderr.flush()

    def stderr_tail(self) -> str:
        """The last lines of its stderr, indented, for a report."""
        return "\n".join(f"  {line}" for line in self.tail) or "  (no output)"

    def check_alive(self) -> None:
        """RuntimeError with the exit code and the end of stderr if the child has exited."""
        code = self.popen.poll()
        if code is not None:
            self._reader.join(timeout=2)
            raise RuntimeError(f"{self.name} (pid {self.pid}) exited with code {code}; "
                               f"the end of its stderr:\n{self.stderr_tail()}")

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT, then SIGKILL after `timeout` s; the exit code (negative: killed by signal)."""
        if self.popen.poll() is None:
            os.kill(self.pid, signal.SIGINT)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                os.kill(self.pid, signal.SIGKILL)
                self.popen.wait()
        self._reader.join(timeout=2)
        return int(self.popen.returncode)
