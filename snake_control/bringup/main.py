"""Bring up the stack without `ros2 launch`: the gait with the simulation node (or the bridge).

    snake-bringup --duration 60 --plot path.png --ros-args -p pressure:=0.55

starts `sim` (with use_sim_time: it publishes /clock at its real_time_factor) and `gait` as
separate processes from a parameter file (default: config/bringup.yaml, installed under
share/snake_control/config), forwards everything from `--ros-args` on to both, waits until they
have discovered each other (checking all the while that none has exited), starts the gait
through its `gait/enable` service (relative: `-r __ns:=/snake` moves it), and records odometry.
After `--duration` simulated seconds (or on Ctrl-C) it stops the gait, prints the undulation
speed (snake_sim.metrics: after two periods of warm-up, over whole periods) and writes a plot
of the path. With `--hardware` it starts `bridge` instead of `sim`, in real time.

Ctrl-C (or SIGTERM) stops everything in order: the gait first (its safe state goes out), then
the simulation or bridge, each by its own pid, SIGINT then SIGKILL; further SIGINT/SIGTERM are
ignored until that is done, and each child's exit code is printed. Children run in their own
sessions so that a terminal's Ctrl-C reaches only this process, and get SIGTERM if it dies.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

PACKAGE = "snake_control"
CONFIG_NAME = "bringup.yaml"
#: Samples of the recorded path per simulated second, for the speed metric.
RESAMPLE_HZ = 100.0
_PR_SET_PDEATHSIG = 1
#: The gait's node name; its `enable` service and parameters are relative to the namespace.
GAIT_NODE = "gait"
#: Lines of a child's stderr kept for the report when it exits early.
STDERR_TAIL_LINES = 20


def say(text: str, err: bool = False) -> None:
    """Print one line in a single write, so a Ctrl-C cannot split it from its newline."""
    stream = sys.stderr if err else sys.stdout
    stream.write(text + "\n")
    stream.flush()


def default_params_file() -> Path:
    """config/bringup.yaml, found by snake_control.resources' one rule.

    Found nowhere: one line naming every path tried and --params-file, then exit code 2.
    """
    from snake_control.resources import ResourceError, config_file

    try:
        return config_file(CONFIG_NAME, "--params-file FILE")
    except ResourceError as exc:
        say(f"snake-bringup: {exc}", err=True)
        raise SystemExit(2) from None


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """(own arguments, the --ros-args part to forward, including the flag itself)."""
    args = list(argv)
    if "--ros-args" in args:
        i = args.index("--ros-args")
        return args[:i], args[i:]
    return args, []


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="snake-bringup",
        description="Start the gait with the simulation node (or the hardware bridge).",
        epilog="Arguments after --ros-args go to every node, e.g. --ros-args -p pressure:=0.55")
    p.add_argument("--params-file", type=Path, default=None,
                   help=f"ROS parameter file for all nodes (default: config/{CONFIG_NAME})")
    p.add_argument("--hardware", action="store_true",
                   help="start the hardware bridge instead of the simulation (real time)")
    p.add_argument("--duration", type=float, default=None,
                   help="run this long (simulated s; wall s with --hardware), then stop; "
                        "default: until Ctrl-C")
    p.add_argument("--plot", type=Path, default=None, help="write a PNG of the path here")
    p.add_argument("--csv", type=Path, default=None,
                   help="write t, com_x, com_y (s since the gait started, m) here")
    p.add_argument("--startup-timeout", type=float, default=30.0,
                   help="wall seconds to wait for the nodes to discover each other")
    return p


def _child_setup() -> None:
    """In the child: its own session (no terminal Ctrl-C), SIGTERM when bringup dies."""
    os.setsid()
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


class Child:
    """One node process of the stack; its stderr is passed through, the last lines kept."""

    def __init__(self, name: str, ros_args: list[str], env: dict[str, str]) -> None:
        self.name = name
        cmd = [sys.executable, "-m", "snake_control.executables", name, *ros_args]
        self.popen = subprocess.Popen(cmd, env=env, preexec_fn=_child_setup,
                                      stderr=subprocess.PIPE)
        self.tail: deque[str] = deque(maxlen=STDERR_TAIL_LINES)
        self._reader = threading.Thread(target=self._pass_stderr, daemon=True)
        self._reader.start()

    def _pass_stderr(self) -> None:
        assert self.popen.stderr is not None
        for raw in self.popen.stderr:
            line = raw.decode(errors="replace")
            self.tail.append(line.rstrip("\n"))
            sys.stderr.write(line)
            sys.stderr.flush()

    def check_alive(self) -> None:
        """RuntimeError with the exit code and the end of stderr if the child has exited."""
        code = self.popen.poll()
        if code is not None:
            self._reader.join(timeout=2)
            tail = "\n".join(f"  {line}" for line in self.tail) or "  (no output)"
            raise RuntimeError(f"{self.name} (pid {self.popen.pid}) exited with code {code}; "
                               f"the end of its stderr:\n{tail}")

    def stop(self, timeout: float = 10.0) -> int:
        if self.popen.poll() is None:
            os.kill(self.popen.pid, signal.SIGINT)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                os.kill(self.popen.pid, signal.SIGKILL)
                self.popen.wait()
        self._reader.join(timeout=2)
        return int(self.popen.returncode)


class Recorder:
    """The bringup's own node: discovery checks, the enable call, odometry and link poses."""

    def __init__(self, ros_args: list[str], children: Sequence[Child] = ()) -> None:
        """`children`: checked while waiting, so an early exit is reported at once."""
        import rclpy
        from geometry_msgs.msg import PoseArray
        from nav_msgs.msg import Odometry
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        from snake_msgs_py.contract import TOPIC_LINK_POSES, TOPIC_ODOM
        from snake_msgs_py.messages import STATE_QOS

        self.context = Context()
        rclpy.init(args=["snake-bringup", *ros_args], context=self.context,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("bringup", context=self.context,
                                      start_parameter_services=False)
        self.children = list(children)
        self.lock = threading.Lock()
        self.odom: list[tuple[float, float, float]] = []
        self.poses: list[tuple[float, np.ndarray]] = []
        self.node.create_subscription(Odometry, TOPIC_ODOM, self._on_odom, STATE_QOS)
        self.node.create_subscription(PoseArray, TOPIC_LINK_POSES, self._on_poses, STATE_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        with contextlib.suppress(Exception):
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)

    @staticmethod
    def _t(stamp: object) -> float:
        return float(stamp.sec) + 1e-9 * float(stamp.nanosec)  # type: ignore[attr-defined]

    def _on_odom(self, msg: object) -> None:
        p = msg.pose.pose.position  # type: ignore[attr-defined]
        with self.lock:
            self.odom.append((self._t(msg.header.stamp), p.x, p.y))  # type: ignore[attr-defined]

    def _on_poses(self, msg: object) -> None:
        xy = np.array([[q.position.x, q.position.y] for q in msg.poses])  # type: ignore[attr-defined]
        with self.lock:
            self.poses.append((self._t(msg.header.stamp), xy))  # type: ignore[attr-defined]

    def latest_stamp(self) -> float:
        with self.lock:
            return self.odom[-1][0] if self.odom else -math.inf

    def wait_for(self, pred: Callable[[], bool], timeout: float, what: str) -> None:
        """Poll `pred`; RuntimeError at once if a child exits, TimeoutError after `timeout`."""
        deadline = time.monotonic() + timeout
        while not pred():
            for child in self.children:
                child.check_alive()
            if time.monotonic() > deadline:
                raise TimeoutError(f"{what} within {timeout:g} s")
            time.sleep(0.02)

    def gait_follows_clock(self) -> bool:
        """Whether the gait node (in our namespace) subscribes to /clock."""
        ns = self.node.get_namespace()
        return any(info.node_name == GAIT_NODE and info.node_namespace == ns
                   for info in self.node.get_subscriptions_info_by_topic("/clock"))

    def wait_for_stack(self, timeout: float, sim: bool) -> None:
        from snake_msgs_py.contract import TOPIC_PRESSURE_SETPOINTS, TOPIC_VALVE_STATES

        n = self.node
        self.wait_for(lambda: n.count_subscribers(TOPIC_VALVE_STATES) >= 1
                      and n.count_subscribers(TOPIC_PRESSURE_SETPOINTS) >= 1
                      and n.count_publishers(TOPIC_VALVE_STATES) >= 1, timeout,
                      "the gait and the actuator node did not discover each other")
        if sim:
            self.wait_for(lambda: self.gait_follows_clock() and bool(self.odom),
                          timeout, "the gait did not subscribe to the simulation's /clock")

    def call(self, service: str, srv_type: object, request: object, timeout: float) -> object:
        client = self.node.create_client(srv_type, service)
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"service {service} did not appear within {timeout:g} s")
        try:
            future = client.call_async(request)
            self.wait_for(future.done, timeout, f"no answer from {service}")
            return future.result()
        finally:
            self.node.destroy_client(client)

    def enable(self, on: bool, timeout: float) -> str:
        from std_srvs.srv import SetBool

        from snake_msgs_py.messages import SERVICE_GAIT_ENABLE

        deadline = time.monotonic() + timeout
        while True:  # in sim time the gait refuses to start until its first /clock: ask again
            res: Any = self.call(SERVICE_GAIT_ENABLE, SetBool, SetBool.Request(data=on),
                                 timeout)
            if res.success or time.monotonic() > deadline:
                return str(res.message)
            for child in self.children:
                child.check_alive()
            time.sleep(0.05)  # poll interval

    def gait_parameters(self, timeout: float) -> dict[str, float]:
        """The gait's period (s) and pressure (MPa), as it runs them."""
        from rcl_interfaces.srv import GetParameters

        names = ["period", "pressure"]
        res = self.call(f"{GAIT_NODE}/get_parameters", GetParameters,
                        GetParameters.Request(names=names), timeout)
        return {n: float(v.double_value)
                for n, v in zip(names, res.values, strict=True)}  # type: ignore[attr-defined]

    def close(self) -> None:
        import rclpy

        with contextlib.suppress(Exception):
            rclpy.shutdown(context=self.context)
        self.thread.join(timeout=2)
        with contextlib.suppress(Exception):
            self.executor.shutdown(timeout_sec=1)
            self.node.destroy_node()


def track(rec: Recorder, t0: float, t1: float = math.inf
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """t (s since t0, to t1 at most, on a 100 Hz grid), com, tail (p_1) and head (p_9)."""
    with rec.lock:
        odom = np.array(rec.odom)
        poses = list(rec.poses)
    keep = odom[:, 0] >= t0 - 1.0 / RESAMPLE_HZ
    odom = odom[keep]
    if len(odom) < 2 or len(poses) < 2:
        raise ValueError("too little odometry recorded")
    t_end = min(odom[-1, 0], t1) - t0
    grid = np.arange(0.0, math.floor(t_end * RESAMPLE_HZ + 1e-9) + 1) / RESAMPLE_HZ
    com = np.column_stack([np.interp(t0 + grid, odom[:, 0], odom[:, i]) for i in (1, 2)])
    pt = np.array([p[0] for p in poses])
    tail = np.column_stack([np.interp(t0 + grid, pt, [p[1][0, i] for p in poses])
                            for i in (0, 1)])
    head = np.column_stack([np.interp(t0 + grid, pt, [p[1][-1, i] for p in poses])
                            for i in (0, 1)])
    return grid, com, tail, head


def write_plot(path: Path, t: np.ndarray, com: np.ndarray, rec: Recorder, t0: float,
               title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.plot(com[:, 0], com[:, 1], "k-", lw=1.5, label="centre of mass")
    with rec.lock:
        poses = [p for p in rec.poses if t0 <= p[0] <= t0 + t[-1]]
    cmap = plt.get_cmap("viridis")
    for n, i in enumerate(np.linspace(0, len(poses) - 1, 8).round().astype(int)):
        stamp, xy = poses[i]
        colour = cmap(n / 7)
        ax.plot(xy[:, 0], xy[:, 1], "-o", color=colour, ms=2.5, lw=1.2,
                label=f"t = {stamp - t0:.0f} s")
        ax.plot(xy[-1, 0], xy[-1, 1], "^", color=colour, ms=6)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x in odom (m)")
    ax.set_ylabel("y in odom (m)")
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def report(rec: Recorder, t0: float, t1: float, period: float,
           args: argparse.Namespace) -> None:
    """Print the speed and distance from t0 to t1; write the plot and CSV if asked."""
    from snake_sim.metrics import MetricError, undulation_speed

    try:
        t, com, tail, head = track(rec, t0, t1)
    except ValueError as exc:
        print(f"snake-bringup: no speed: {exc}", file=sys.stderr)
        return
    moved = float(np.linalg.norm(com[-1] - com[0]))
    try:
        speed = undulation_speed(t, com, tail, head, period)
        speed_text = f"{speed * 100:.3f} cm/s"
    except MetricError as exc:
        speed_text = f"not measurable ({exc})"
    print(f"ran {t[-1]:.2f} s: centre of mass moved {moved * 100:.2f} cm; "
          f"undulation speed {speed_text}")
    if args.csv:
        np.savetxt(args.csv, np.column_stack([t, com]), delimiter=",",
                   header="t_s,com_x_m,com_y_m", comments="")
        print(f"wrote {args.csv}")
    if args.plot:
        write_plot(args.plot, t, com, rec, t0, f"gait against the simulation: {speed_text}")
        print(f"wrote {args.plot}")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    own, ros_args = split_ros_args(argv[1:])
    args = build_parser().parse_args(own)
    params_file = args.params_file or default_params_file()
    if not params_file.exists():
        print(f"snake-bringup: parameter file {params_file} does not exist", file=sys.stderr)
        return 2
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    sim = not args.hardware
    common = ["--ros-args", "--params-file", str(params_file)]
    forwarded = ros_args[1:]
    time_args = ["-p", "use_sim_time:=true"] if sim else []
    from snake_control.nodes.runtime import catch_stop_signals, ignore_stop_signals

    catch_stop_signals()
    children: list[Child] = []
    rec: Recorder | None = None
    t0: float | None = None
    t1 = math.inf
    period = 2.0
    code = 0
    try:
        children.append(Child("sim" if sim else "bridge", [*common, *time_args, *forwarded],
                              env))
        children.append(Child("gait", [*common, *time_args, *forwarded,
                                       "-p", "autostart:=false"], env))
        say("started " + ", ".join(f"{c.name} (pid {c.popen.pid})" for c in children)
            + f" with {params_file}")
        rec = Recorder(forwarded and ["--ros-args", *forwarded], children)
        rec.wait_for_stack(args.startup_timeout, sim)
        gait_params = rec.gait_parameters(args.startup_timeout)
        period = gait_params["period"]
        say(f"gait parameters: pressure {gait_params['pressure']:g} MPa, period {period:g} s")
        message = rec.enable(True, args.startup_timeout)
        match = re.search(r"anchored at t = ([0-9.eE+-]+) s", message)
        t0 = float(match.group(1)) if match else rec.latest_stamp()
        say(f"gait started at t = {t0:.3f} s; "
            + (f"running {args.duration:g} s" if args.duration else "Ctrl-C to stop"))
        while True:
            for child in children:
                child.check_alive()
            if args.duration is not None and (
                    (sim and rec.latest_stamp() >= t0 + args.duration)
                    or (not sim and time.time() >= t0 + args.duration)):
                break
            time.sleep(0.05)
        t1 = t0 + args.duration if args.duration is not None else rec.latest_stamp()
        rec.enable(False, 10.0)
    except KeyboardInterrupt:
        say("snake-bringup: stopping", err=True)
        if rec is not None:
            t1 = rec.latest_stamp()
    except (TimeoutError, RuntimeError) as exc:
        print(f"snake-bringup: {exc}", file=sys.stderr)
        code = 1
    finally:
        ignore_stop_signals()  # a second Ctrl-C or a SIGTERM must not cut the stop short
        for child in reversed(children):  # the gait first: its safe state goes out
            child_code = child.stop()
            say(f"{child.name} (pid {child.popen.pid}) exited with code {child_code}")
            if child_code != 0:
                tail = "\n".join(f"  {line}" for line in child.tail) or "  (no output)"
                say(f"snake-bringup: the end of {child.name}'s stderr:\n{tail}", err=True)
        if rec is not None:
            if sim and t0 is not None:
                report(rec, t0, t1, period, args)
            rec.close()
    return code
