"""How a program starts a node: `python -m snake_control.stack.child PARENT_PID NAME [args]`.

A child must end when the program that started it (bringup, the campaign) ends, even by
SIGKILL, or it keeps a valve open. Linux delivers a parent-death signal (PR_SET_PDEATHSIG) for
that, but arming it between fork and exec (`preexec_fn`) runs Python in a forked copy of a
threaded process, which can deadlock. So the child arms it itself, first thing after exec, and
then checks that its parent is still the program that started it: had the program died before
the signal was armed, the child would already belong to another parent, and it exits instead of
running unsupervised. The node turns the SIGTERM into its ordinary safe stop.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys

_PR_SET_PDEATHSIG = 1
#: Exit code when the parent is already gone: the node never started.
ORPHANED = 3


def arm_parent_death_signal(sig: int = signal.SIGTERM) -> bool:
    """Ask the kernel to send `sig` when this process's parent ends; False where it cannot."""
    with contextlib.suppress(OSError, AttributeError):
        return int(ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(sig))) == 0
    return False


def main(argv: list[str]) -> int:
    if len(argv) < 3 or not argv[1].isdigit():
        print("usage: python -m snake_control.stack.child PARENT_PID NAME [args]",
              file=sys.stderr)
        return 2
    parent, name = int(argv[1]), argv[2]
    arm_parent_death_signal()
    if os.getppid() != parent:
        print(f"snake_control: {name}: its parent (pid {parent}) is gone; not starting",
              file=sys.stderr)
        return ORPHANED
    from snake_control.executables import run

    return run(name, [argv[0], *argv[3:]])


if __name__ == "__main__":
    sys.exit(main(sys.argv))
