"""How every node of the stack runs as a process: init, spin, and a safe end on Ctrl-C/SIGTERM.

rclpy's own signal handler shuts the context down before user code runs again, so nothing could
be published on the way out. Here SIGINT and SIGTERM raise KeyboardInterrupt instead; the node's
`on_exit()` then runs with the context still up (the gait sends its safe state), and only then
is rclpy shut down. ExternalShutdownException (another part of the process shut rclpy down) is
caught too. Both are a normal end: exit code 0.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable
from types import FrameType
from typing import Any

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import ok, try_shutdown

#: Longest the executor blocks, so that a signal is seen even when no timer fires
#: (a sim-time node whose /clock has stopped).
SPIN_TIMEOUT_S = 0.1


class StartupError(Exception):
    """A node cannot start (a bad parameter value); the message says which and why."""


def logger(node: Node) -> Any:
    """The node's logger (rclpy's get_logger has no type hints)."""
    return node.get_logger()


#: The stop signal this process received, if any (set before KeyboardInterrupt is raised).
stop_signal: str | None = None


def interrupt(signum: int, frame: FrameType | None) -> None:
    """A SIGINT/SIGTERM handler that raises KeyboardInterrupt (shared with bringup)."""
    global stop_signal
    stop_signal = signal.Signals(signum).name
    raise KeyboardInterrupt(stop_signal)


def catch_stop_signals() -> None:
    """SIGINT and SIGTERM raise KeyboardInterrupt from now on."""
    signal.signal(signal.SIGINT, interrupt)
    signal.signal(signal.SIGTERM, interrupt)


def ignore_stop_signals() -> None:
    """SIGINT and SIGTERM are ignored from now on: an ordered stop must not be cut short."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


class StackNode(Node):
    """A node of this stack: how `run_node` spins it and ends it.

    Subclasses override `spin` to pace themselves (the simulation does) and `on_exit` to leave
    the robot safe while the context is still up (the gait publishes its safe state).
    """

    def spin(self, executor: Executor) -> None:
        """Run until rclpy shuts down or a signal raises KeyboardInterrupt."""
        while ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)

    def on_exit(self) -> None:
        """Called once on the way out, before destroy_node, with rclpy still up."""


def _help(argv: list[str], make: Callable[[], StackNode]) -> str | None:
    """The node's help if its own arguments (outside --ros-args) ask for it, else None: a node
    takes no options of its own, and `--help` must not start it (the bridge would open the
    robot's port)."""
    from rclpy.utilities import remove_ros_args

    try:
        own = remove_ros_args(args=list(argv))[1:]
    except RuntimeError:  # an unknown ROS argument: rclpy.init says which
        return None
    if not any(a in ("-h", "--help") for a in own):
        return None
    module = sys.modules[make.__module__]
    prog = (argv[0].rsplit("/", 1)[-1] if argv else "") or make.__module__
    summary = (module.__doc__ or "").strip().split("\n\n")[0]
    table = getattr(module, "PARAMETERS", None)
    return f"{summary}\n\n" + (table.help_text(prog) if table is not None else "")


def run_node(argv: list[str] | None, make: Callable[[], StackNode]) -> int:
    """Init rclpy with `argv` (its --ros-args), build the node, spin until a signal, end safely.

    Returns 0 after a signal or `--help`, 2 if the node refused to start.
    """
    text = _help(argv if argv is not None else sys.argv, make)
    if text is not None:
        sys.stdout.write(text)
        return 0
    args = argv if argv is not None else sys.argv
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as exc:
        if type(exc).__name__ != "UnknownROSArgsError":  # rclpy's, a word after --ros-args
            raise
        prog = (args[0].rsplit("/", 1)[-1] if args else "") or "node"
        print(f"error: {prog}: unknown ROS arguments {exc} after --ros-args (allowed there: "
              f"-p NAME:=VALUE, -r FROM:=TO, --params-file FILE, --log-level LEVEL and the "
              f"other ROS 2 arguments; the node's parameters: {prog} --help)", file=sys.stderr)
        return 2
    catch_stop_signals()
    node: StackNode | None = None
    try:
        try:
            node = make()
        except StartupError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        node.spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # A KeyboardInterrupt raised while compiled code runs comes out as another exception:
        # SystemError from a numba-compiled call (the simulation's step), RuntimeError "Unable
        # to convert call argument" from a pybind11 call inside rclpy's executor (seen on the
        # gait's stop). After a stop signal that is the same ordered stop, not a crash.
        if stop_signal is None:
            raise
    finally:
        # A second Ctrl-C during the safe stop must not cut it short.
        ignore_stop_signals()
        if node is not None:
            if ok():
                node.on_exit()
            node.destroy_node()  # type: ignore[no-untyped-call]  # rclpy's, untyped
        try_shutdown()
    return 0
