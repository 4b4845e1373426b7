"""Run real ROS 2 nodes in separate processes, isolated on this machine, and watch them.

Shared by the tests and the benchmarks (and free for the bridge's tests):

- `RosEnv`: the environment every ROS process gets: discovery on localhost only, its own
  `ROS_DOMAIN_ID` (leased through a lock file, so parallel runs never share one), a temporary
  `ROS_LOG_DIR` and the fast-discovery Fast DDS profile in `tests/support/fastdds_profile.xml`.
- `NodeProcess`: one executable started as a child process with `--ros-args`, stopped by its own
  pid with SIGINT, then SIGKILL if it does not exit in time.
- `Probe`: an rclpy node inside the test process, in its own context and domain, that records
  messages with receive timestamps, publishes, calls services and sets remote parameters, and
  waits for discovery by polling publisher/subscriber counts (never a fixed sleep).
- `SteppedClock`: /clock from the probe in lock-step with a node's replies, so that a node's
  timing is measured in simulated time, independent of the machine's load.
- `shm_clean()`: `fastdds shm clean`, for the segments a killed process leaves in /dev/shm,
  run only while no run on this machine is inside a `ros_env` (parallel test workers).
"""

from __future__ import annotations

import contextlib
import fcntl
import math
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

PROFILE = Path(__file__).resolve().with_name("fastdds_profile.xml")
#: Children start here, so `python -m snake_control...` runs this source tree.
SOURCE_ROOT = Path(__file__).resolve().parents[2]
#: Domain ids handed out; 0 (the default, where a developer's own nodes live) is never used.
DOMAIN_IDS = range(1, 101)
_LOCK_DIR = Path(tempfile.gettempdir()) / "snake_ros_domains"
#: Held shared by every `ros_env` while its participants live; `shm_clean` needs it exclusive.
SHM_LOCK = _LOCK_DIR / "shm.lock"

#: Variables that could widen discovery beyond this machine or point at another profile.
_DROPPED_VARS = ("ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER",
                 "FASTDDS_DEFAULT_PROFILES_FILE", "RMW_IMPLEMENTATION")


def isolated_environ(domain_id: int, log_dir: Path,
                     base: Mapping[str, str] | None = None) -> dict[str, str]:
    """A copy of `base` (default os.environ) that keeps DDS on localhost, in `domain_id`."""
    env = dict(os.environ if base is None else base)
    for var in _DROPPED_VARS:
        env.pop(var, None)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_LOG_DIR"] = str(log_dir)
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(PROFILE)
    env["PYTHONUNBUFFERED"] = "1"
    env["AMENT_PREFIX_PATH"] = with_this_prefix(env.get("AMENT_PREFIX_PATH", ""))
    return env


def with_this_prefix(ament_prefix_path: str) -> str:
    """AMENT_PREFIX_PATH with this interpreter's prefix first (the venv's ament index)."""
    rest = [p for p in ament_prefix_path.split(os.pathsep) if p and p != sys.prefix]
    return os.pathsep.join([sys.prefix, *rest])


def isolate_this_process(log_dir: Path) -> None:
    """Apply the isolation to os.environ, before this process creates any DDS participant.

    The domain id of the test process's own nodes is passed per context (`Probe`), so only the
    variables that must be equal for all of them are set here.
    """
    env = isolated_environ(0, log_dir)
    del env["ROS_DOMAIN_ID"]
    os.environ.pop("ROS_DOMAIN_ID", None)
    for var in _DROPPED_VARS:
        os.environ.pop(var, None)
    os.environ.update(env)
    log_dir.mkdir(parents=True, exist_ok=True)


class DomainLease:
    """A ROS_DOMAIN_ID held by this process alone (an flock on a file per id) until release()."""

    _next = random.randrange(len(DOMAIN_IDS))

    def __init__(self) -> None:
        _LOCK_DIR.mkdir(parents=True, exist_ok=True)
        for _ in range(len(DOMAIN_IDS)):
            candidate = DOMAIN_IDS[DomainLease._next % len(DOMAIN_IDS)]
            DomainLease._next += 1
            handle = open(_LOCK_DIR / f"{candidate}.lock", "w")  # noqa: SIM115 - held open
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                handle.close()
                continue
            self.domain_id = candidate
            self._handle: IO[str] | None = handle
            return
        raise RuntimeError(f"every ROS_DOMAIN_ID in {DOMAIN_IDS} is leased by another run")

    def release(self) -> None:
        if self._handle is not None:
            self._handle.close()  # closing drops the flock
            self._handle = None


@dataclass
class RosEnv:
    """Where one test's ROS processes live: a leased domain and a log directory."""

    domain_id: int
    log_dir: Path

    def environ(self, extra: Mapping[str, str] | None = None) -> dict[str, str]:
        env = isolated_environ(self.domain_id, self.log_dir)
        env.update(extra or {})
        return env


@contextlib.contextmanager
def ros_env(log_dir: Path) -> Iterator[RosEnv]:
    """A RosEnv with a freshly leased domain, released (and /dev/shm cleaned) afterwards."""
    lease = DomainLease()
    log_dir.mkdir(parents=True, exist_ok=True)
    try:
        with shm_in_use():
            yield RosEnv(lease.domain_id, log_dir)
    finally:
        lease.release()
        shm_clean()


def fastdds_tool() -> str | None:
    """The `fastdds` CLI next to this interpreter (the venv's), else on PATH."""
    beside = Path(sys.executable).with_name("fastdds")
    return str(beside) if beside.exists() else shutil.which("fastdds")


@contextlib.contextmanager
def shm_in_use(lock: Path = SHM_LOCK) -> Iterator[None]:
    """A shared lock on `lock` while this run's DDS participants may live (see shm_clean)."""
    lock.parent.mkdir(parents=True, exist_ok=True)
    with open(lock, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_SH)
        yield  # closing the file drops the lock


def shm_clean(lock: Path = SHM_LOCK) -> bool:
    """`fastdds shm clean` unless a run on this machine is inside a `ros_env`; whether it ran.

    The tool deletes the files of every segment whose lock file it can lock, and a starting
    process creates a segment's files a moment before it locks them: a clean beside a starting
    node (another test worker's) can take its segment away. So it runs only while it holds
    `lock` exclusively; the last run to leave its `ros_env` cleans up after all of them.
    """
    tool = fastdds_tool()
    if tool is None:
        return False
    lock.parent.mkdir(parents=True, exist_ok=True)
    with open(lock, "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return False
        subprocess.run([tool, "shm", "clean"], stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL, timeout=60, check=False)
    return True


def executable_argv(name: str) -> list[str]:
    """How to start executable `name` of snake_control without depending on PATH.

    This interpreter with `-m`, started in SOURCE_ROOT: the children run the same source tree
    as the tests themselves (also after `pip install .`). tests/install/test_ros2_run.py runs the
    installed copy on purpose, through its launchers and console scripts.
    """
    return [sys.executable, "-m", "snake_control.executables", name]


class NodeProcess:
    """One ROS executable in a child process; output goes to files in the env's log dir."""

    def __init__(self, env: RosEnv, argv: Sequence[str], *, ros_args: Sequence[str] = (),
                 label: str | None = None, extra_env: Mapping[str, str] | None = None,
                 cwd: Path | None = None) -> None:
        """`cwd` defaults to the source tree; give another to run the installed package."""
        self.label = label or Path(argv[-1]).name
        stem = f"{self.label}-{os.getpid()}-{time.monotonic_ns()}"
        self.stdout_path = env.log_dir / f"{stem}.out"
        self.stderr_path = env.log_dir / f"{stem}.err"
        cmd = [*argv, *(["--ros-args", *ros_args] if ros_args else [])]
        self.argv = cmd
        with open(self.stdout_path, "wb") as out, open(self.stderr_path, "wb") as err:
            self.popen = subprocess.Popen(cmd, stdout=out, stderr=err, stdin=subprocess.DEVNULL,
                                          env=env.environ(extra_env), cwd=cwd or SOURCE_ROOT)
        self.pid = self.popen.pid

    @classmethod
    def executable(cls, env: RosEnv, name: str, *ros_args: str, label: str | None = None,
                   extra_env: Mapping[str, str] | None = None) -> NodeProcess:
        """Start `python -m snake_control.executables NAME --ros-args ROS_ARGS`."""
        return cls(env, executable_argv(name), ros_args=ros_args, label=label or name,
                   extra_env=extra_env)

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

    def alive(self) -> bool:
        return self.popen.poll() is None

    def stdout(self) -> str:
        return self.stdout_path.read_text(errors="replace")

    def stderr(self) -> str:
        return self.stderr_path.read_text(errors="replace")

    def output(self) -> str:
        """Both streams, for assertion messages and log checks."""
        return f"--- {self.label} stdout ---\n{self.stdout()}--- {self.label} stderr ---\n" \
               f"{self.stderr()}"

    def interrupt(self) -> None:
        """Send SIGINT (Ctrl-C) to this process alone."""
        if self.alive():
            os.kill(self.pid, signal.SIGINT)

    def wait(self, timeout: float) -> int | None:
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT, then SIGKILL after `timeout` s; the exit code (negative: killed by signal)."""
        if self.alive():
            self.interrupt()
            if self.wait(timeout) is None:
                os.kill(self.pid, signal.SIGKILL)
                self.popen.wait(timeout=30)
        return int(self.popen.returncode)


@dataclass
class Sample:
    """A message and when the probe got it: time.monotonic and time.time (system clock), s,
    and, on a recorder driven by a SteppedClock, the simulated time it belongs to."""

    t: float
    msg: Any
    wall: float = 0.0
    sim: float = math.nan


@dataclass
class Recorder:
    """Every message on one topic, in arrival order; safe to read while the probe spins."""

    topic: str
    samples: list[Sample] = field(default_factory=list)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)
    #: Set by SteppedClock: stamps each sample with the simulated time, then is told of it.
    sim_clock: Callable[[], float] | None = None
    on_add: Callable[[], None] | None = None

    def add(self, msg: Any) -> None:
        sim = self.sim_clock() if self.sim_clock is not None else math.nan
        with self._lock:
            self.samples.append(Sample(time.monotonic(), msg, time.time(), sim))
        if self.on_add is not None:
            self.on_add()

    def snapshot(self) -> list[Sample]:
        with self._lock:
            return list(self.samples)

    def messages(self) -> list[Any]:
        return [s.msg for s in self.snapshot()]

    def last(self) -> Any:
        """The newest message, None before the first."""
        with self._lock:
            return self.samples[-1].msg if self.samples else None

    def __len__(self) -> int:
        with self._lock:
            return len(self.samples)

    def clear(self) -> None:
        with self._lock:
            self.samples.clear()


def answer_s(rec: Recorder, seen: int, timeout: float = 15.0) -> float:
    """The answer on a latched time topic (gait/started_at, sim/reset_at) to a call made when
    `rec` held `seen` messages: the first one after them, as seconds."""
    wait_for(lambda: len(rec) > seen, timeout, f"a message on {rec.topic}")
    stamp = rec.snapshot()[seen].msg
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def wait_for(predicate: Callable[[], bool], timeout: float, what: str,
             poll_s: float = 0.01) -> None:
    """Poll `predicate` until it holds; TimeoutError naming `what` after `timeout` s."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(poll_s)


class Probe:
    """A node in the test process: its own rclpy context in `domain_id`, spun in a thread."""

    def __init__(self, domain_id: int, name: str = "probe", *,
                 parameter_overrides: Sequence[Any] = (), events_executor: bool = False) -> None:
        """`events_executor`: rclpy's EventsExecutor, cheaper per message (for benchmarks)."""
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions

        self.context = Context()
        rclpy.init(args=[], context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node(name, context=self.context, parameter_overrides=list(parameter_overrides),
                         start_parameter_services=False)
        if events_executor:
            from rclpy.experimental.events_executor import EventsExecutor

            self._executor: Any = EventsExecutor(context=self.context)
        else:
            self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        #: Called first on close() (a SteppedClock's stop), newest first.
        self.on_close: list[Callable[[], None]] = []
        self._thread = threading.Thread(target=self._spin, name=f"{name}-spin", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        with contextlib.suppress(ExternalShutdownException):
            while self.context.ok():
                self._executor.spin_once(timeout_sec=0.05)

    # --- topics -----------------------------------------------------------------------------

    def record(self, topic: str, msg_type: Any, qos: Any = 10) -> Recorder:
        rec = Recorder(topic)
        self.node.create_subscription(msg_type, topic, rec.add, qos)
        return rec

    def publisher(self, topic: str, msg_type: Any, qos: Any = 10) -> Any:
        return self.node.create_publisher(msg_type, topic, qos)

    def wait_for_publishers(self, topic: str, count: int = 1, timeout: float = 15.0) -> None:
        wait_for(lambda: self.node.count_publishers(topic) >= count, timeout,
                 f"{count} publisher(s) on {topic}")

    def wait_for_publishers_gone(self, topic: str, timeout: float = 15.0) -> None:
        """Until no publisher on `topic` is left (its process ended and DDS noticed)."""
        wait_for(lambda: self.node.count_publishers(topic) == 0, timeout,
                 f"the publishers on {topic} to go")

    def wait_for_subscribers(self, topic: str, count: int = 1, timeout: float = 15.0) -> None:
        wait_for(lambda: self.node.count_subscribers(topic) >= count, timeout,
                 f"{count} subscriber(s) on {topic}")

    def subscriber_nodes(self, topic: str) -> set[str]:
        """Fully qualified names of the nodes that subscribe to `topic`."""
        return {f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                for i in self.node.get_subscriptions_info_by_topic(topic)}

    def wait_for_node_subscribed(self, topic: str, node: str, timeout: float = 15.0) -> None:
        """Until node `node` (fully qualified, e.g. /gait) subscribes to `topic`."""
        wait_for(lambda: node in self.subscriber_nodes(topic), timeout,
                 f"{node} subscribed to {topic}")

    def wait_for_matched(self, publisher: Any, count: int = 1, timeout: float = 15.0) -> None:
        """Until `publisher` (ours) is matched with `count` subscriptions: then nothing is lost."""
        wait_for(lambda: publisher.get_subscription_count() >= count, timeout,
                 f"{count} matched subscription(s) of {publisher.topic_name}")

    def wait_for_messages(self, rec: Recorder, count: int = 1, timeout: float = 15.0) -> None:
        wait_for(lambda: len(rec) >= count, timeout, f"{count} message(s) on {rec.topic}")

    # --- services and parameters ------------------------------------------------------------

    def call(self, service: str, srv_type: Any, request: Any | None = None,
             timeout: float = 15.0) -> Any:
        """Call `service` and return its response (after waiting for the server to appear)."""
        client = self.node.create_client(srv_type, service)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise TimeoutError(f"service {service} did not appear within {timeout:g} s")
            future = client.call_async(request if request is not None else srv_type.Request())
            wait_for(future.done, timeout, f"the response of {service}")
            return future.result()
        finally:
            self.node.destroy_client(client)

    def set_parameters(self, node_name: str, values: Mapping[str, Any],
                       timeout: float = 15.0) -> list[Any]:
        """Set parameters of a remote node at once; its SetParametersResult list, in order."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        req = SetParameters.Request()
        req.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        return list(self.call(f"{node_name}/set_parameters", SetParameters, req, timeout).results)

    def get_parameters(self, node_name: str, names: Sequence[str],
                       timeout: float = 15.0) -> dict[str, Any]:
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        req = GetParameters.Request()
        req.names = list(names)
        res = self.call(f"{node_name}/get_parameters", GetParameters, req, timeout)
        return {n: parameter_value_to_python(v) for n, v in zip(names, res.values, strict=True)}

    # --- life cycle ---------------------------------------------------------------------------

    def close(self) -> None:
        import rclpy

        for stop in reversed(self.on_close):
            stop()
        self.on_close.clear()
        if self.context.ok():
            rclpy.shutdown(context=self.context)
        self._thread.join(timeout=5)
        self._executor.shutdown(timeout_sec=1)
        self.node.destroy_node()

    def __enter__(self) -> Probe:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SteppedClock:
    """/clock from the probe in lock-step with a node that answers every tick.

    Publishes t, waits until `replies` (a Recorder of a topic the node publishes on each tick:
    the gait with publish_rate_hz 1000 and 5 ms steps) has a new message, then publishes
    t + step_s. Every reply is stamped with the simulated time it answers (Sample.sim), so the
    node's timing is measured in its own time, to a step or two, however slowly the machine
    runs: a stall of either process only stretches the wall time.

    A tick that gets no answer within `give_up_s` of wall time is followed by the next one
    anyway: /clock is best effort (a tick can be lost), a reply can be lost before the node's
    writer has matched this subscription, and after a jump back a node's timers wait a period.
    Sending the same time again would wake no timer. A lost tick makes the node see the next
    one: what it does then is stamped one step late. So is, rarely, a node's second message of
    one tick that arrives after the next tick is out; it carries the same state as the first,
    so it moves no change of state.
    """

    def __init__(self, probe: Probe, replies: Recorder, start_s: float, step_s: float = 0.005,
                 give_up_s: float = 0.5, also_stamp: Sequence[Recorder] = ()) -> None:
        """`also_stamp`: more recorders whose samples get the simulated time (Sample.sim)."""
        from rosgraph_msgs.msg import Clock

        from snake_msgs_py.messages import CLOCK_QOS

        self._msg = Clock
        self._pub = probe.publisher("/clock", Clock, CLOCK_QOS)
        self.step_ns = round(step_s * 1e9)
        self._t_ns = round(start_s * 1e9)
        self._jump_to_ns: int | None = None
        self._give_up_s = give_up_s
        #: Ticks that got no answer in time (lost, or nothing due): for diagnosis.
        self.unanswered = 0
        self._lock = threading.Lock()
        self._replied = threading.Event()
        self._stop = threading.Event()
        self._replies = replies
        replies.sim_clock = self.now
        replies.on_add = self._replied.set
        for rec in also_stamp:
            rec.sim_clock = self.now
        self._thread = threading.Thread(target=self._run, name="stepped-clock", daemon=True)
        probe.on_close.append(self.stop)

    def start(self) -> SteppedClock:
        self._thread.start()
        return self

    def now(self) -> float:
        """The simulated time last published, s."""
        with self._lock:
            return self._t_ns * 1e-9

    def jump_to(self, t_s: float) -> None:
        """Make the next tick t_s (a restarted simulation: a jump back)."""
        with self._lock:
            self._jump_to_ns = round(t_s * 1e9)

    def _publish(self) -> None:
        from builtin_interfaces.msg import Time

        with self._lock:
            ns = self._t_ns
        self._pub.publish(self._msg(clock=Time(sec=ns // 1_000_000_000,
                                               nanosec=ns % 1_000_000_000)))

    def _run(self) -> None:
        while not self._stop.is_set():
            self._replied.clear()
            self._publish()
            if not self._replied.wait(self._give_up_s):
                self.unanswered += 1
            with self._lock:
                if self._jump_to_ns is not None:
                    self._t_ns, self._jump_to_ns = self._jump_to_ns, None
                else:
                    self._t_ns += self.step_ns

    def stop(self) -> None:
        self._stop.set()
        self._replied.set()
        self._thread.join(timeout=5)


class ProcessGroup:
    """Processes started for one test; stop_all() stops each by its own pid, newest first."""

    def __init__(self, env: RosEnv) -> None:
        self.env = env
        self.procs: list[NodeProcess] = []

    def executable(self, name: str, *ros_args: str, label: str | None = None,
                   extra_env: Mapping[str, str] | None = None) -> NodeProcess:
        proc = NodeProcess.executable(self.env, name, *ros_args, label=label, extra_env=extra_env)
        self.procs.append(proc)
        return proc

    def argv(self, argv: Sequence[str], *ros_args: str, label: str | None = None,
             cwd: Path | None = None) -> NodeProcess:
        proc = NodeProcess(self.env, argv, ros_args=ros_args, label=label, cwd=cwd)
        self.procs.append(proc)
        return proc

    def stop_all(self, timeout: float = 10.0) -> dict[str, int]:
        codes = {}
        for proc in reversed(self.procs):
            codes[f"{proc.label}[{proc.pid}]"] = proc.stop(timeout)
        return codes

    def outputs(self) -> str:
        return "\n".join(p.output() for p in self.procs)
