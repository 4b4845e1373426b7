"""Commissioning: `snake-valve-check` / `ros2 run snake_control valve_check`, through the bridge.

    snake-valve-check --pressure 0.3 --valve-time 2 --ros-args -r __ns:=/snake

Waits for the bridge (a subscriber on `valve_states`, a publisher on `applied/pressures` that
reports, and its actuator report on /diagnostics), refuses to start while any other node
publishes `valve_states` (the gait, even stopped, repeats its safe state) or while the bridge's
report says it accepted a command less than 1 s ago (a publisher not discovered yet) or its
link is not up, then runs snake_control.hardware.commissioning's plan: each
valve alone in the contract's order with its segment's regulator at the test pressure, then each
regulator alone to the test pressure with every valve vented. It prints what it commands, what
the bridge applied (`applied/valve_states`) and what the monitors read back
(`applied/pressures`, measured), a PASS/FAIL line per regulator and a summary. At the end, on
Ctrl-C/SIGTERM and on any error it publishes the safe state (every valve vented, every setpoint
0); should another publisher of `valve_states` appear during the run, it stops the same way.

Exit code: 0 all passed, 1 a regulator or valve failed, 2 refused to start (bad option, no
bridge, another publisher), 130 interrupted.

Options (before --ros-args): `--pressure MPa` (default 0.3; within the hardware profile's
range), `--valve-time s` (default 2), `--regulator-time s` (default: the profile's settling time
+ 1 s), `--print-period s` (default 0.25: readings while a regulator is held),
`--hardware-profile FILE` (default the package's ITV2050 profile, the bridge's default; give the
bridge's if it runs another), `--discovery-timeout s` (default 60).
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from snake_control.hardware import profile as hardware_profile
from snake_control.hardware.commissioning import Step, judge_regulator, plan
from snake_control.hardware.pressure_monitor import GRACE_S
from snake_control.hardware.profile import HardwareProfile, ProfileError
from snake_control.nodes.threaded_node import ThreadedNode
from snake_msgs_py.command import Command
from snake_msgs_py.contract import (
    PA_PER_MPA,
    TOPIC_APPLIED_PRESSURES,
    TOPIC_APPLIED_VALVES,
    TOPIC_PRESSURE_SETPOINTS,
    TOPIC_VALVE_STATES,
)
from snake_msgs_py.robot import REGULATOR_NAMES

NODE_NAME = "valve_check"
#: Commands are repeated at this rate: the bridge applies only fresh ones (0.5 s).
REPEAT_HZ = 20.0
EXIT_FAILED, EXIT_REFUSED, EXIT_INTERRUPTED = 1, 2, 130
#: A bridge that accepted a command more recently than this is being driven by someone else.
BUSY_COMMAND_AGE_S = 1.0


class RefusedError(Exception):
    """valve_check cannot (or must not) start, or must stop: the message says why."""


def say(text: str) -> None:
    sys.stdout.write(text + "\n")
    sys.stdout.flush()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="snake-valve-check",
        description="Open each valve alone, then step each regulator, through the bridge; "
                    "print what the monitors read back and a PASS/FAIL line per regulator.",
        epilog="Arguments after --ros-args go to the node, e.g. --ros-args -r __ns:=/snake")
    p.add_argument("--pressure", type=float, default=0.3,
                   help="test pressure, MPa (default 0.3)")
    p.add_argument("--valve-time", type=float, default=2.0,
                   help="seconds each valve is open (default 2)")
    p.add_argument("--regulator-time", type=float, default=None,
                   help="seconds each regulator is held (default: settling time + 1 s)")
    p.add_argument("--print-period", type=float, default=0.25,
                   help="seconds between printed readings while a regulator is held")
    p.add_argument("--hardware-profile", default=None,
                   help="the bridge's hardware profile (default: the package's ITV2050 one)")
    p.add_argument("--discovery-timeout", type=float, default=60.0,
                   help="seconds to wait for the bridge")
    return p


def settling_time_s(profile: HardwareProfile) -> float:
    """The regulator's settling time from the profile."""
    return profile.settling_time_s


def check_options(args: argparse.Namespace, profile: HardwareProfile) -> tuple[float, float]:
    """(test pressure Pa, regulator hold s), or RefusedError naming the value and its range."""
    test_pa = args.pressure * PA_PER_MPA
    low, high = profile.pressure_min_pa, profile.max_setpoint_pa
    if not low <= test_pa <= high:
        raise RefusedError(f"--pressure {args.pressure:g} MPa; allowed {low / PA_PER_MPA:g} to "
                      f"{high / PA_PER_MPA:g} MPa ({profile.regulator_model} profile "
                      f"{profile.source})")
    hold = args.regulator_time if args.regulator_time is not None \
        else settling_time_s(profile) + GRACE_S
    for name, value, lo, hi in (("--valve-time", args.valve_time, 0.1, 60.0),
                                ("--regulator-time", hold, 0.1, 60.0),
                                ("--print-period", args.print_period, 0.02, 10.0),
                                ("--discovery-timeout", args.discovery_timeout, 0.5, 600.0)):
        if not lo <= value <= hi:
            raise RefusedError(f"{name} {value:g} s; allowed {lo:g} to {hi:g} s")
    return test_pa, hold


#: What rmw reports as the node of an endpoint whose node is not discovered yet.
UNKNOWN_NODE_NAME = "_NODE_NAME_UNKNOWN_"
#: How long the busy check waits for such a node's name before refusing without it.
NAME_WAIT_S = 2.0


def refuse_if_commanded(vc: ValveCheck) -> None:
    """RefusedError if another node publishes commands, or the bridge says it got one lately.

    The graph may not show a node discovered late; the bridge's own `command age s` does.
    """
    others = vc.other_command_publishers()
    # an endpoint can be discovered before its node's name: give discovery a moment to name it
    deadline = time.monotonic() + NAME_WAIT_S
    while any(UNKNOWN_NODE_NAME in o for o in others) and time.monotonic() < deadline:
        time.sleep(0.05)
        others = vc.other_command_publishers()
    if others:
        named = sorted({o if UNKNOWN_NODE_NAME not in o else "a node not yet named by discovery"
                        for o in others})
        raise RefusedError(f"refused: {', '.join(named)} publish(es) {TOPIC_VALVE_STATES}; stop "
                           "the gait (or that node) first: two command sources would fight")
    with vc.latest.lock:
        diag = dict(vc.latest.diagnostics or {})
    if diag.get("link", "up") != "up":
        raise RefusedError(f"refused: the bridge's link is {diag['link']} (see /diagnostics)")
    age = diag.get("command age s", "never")
    if age != "never" and float(age) < BUSY_COMMAND_AGE_S:
        raise RefusedError(f"refused: the bridge accepted a command {float(age):.2f} s ago from "
                           "another node; stop the gait (or that node) first")


@dataclass
class _Latest:
    """The newest applied valves and measured pressures from the bridge."""

    lock: threading.Lock = field(default_factory=threading.Lock)
    valves: tuple[int, ...] | None = None
    pressures: tuple[float, ...] | None = None
    pressure_count: int = 0
    #: The key/values of the newest actuator report on /diagnostics.
    diagnostics: dict[str, str] | None = None


class ValveCheck(ThreadedNode):
    """The node: its own rclpy context, spun in a thread while the routine runs in this one."""

    def __init__(self, ros_args: Sequence[str]) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Float64MultiArray, UInt8MultiArray

        from snake_msgs_py.contract import TOPIC_DIAGNOSTICS
        from snake_msgs_py.messages import COMMAND_QOS, DIAGNOSTICS_QOS

        super().__init__("snake-valve-check", NODE_NAME, ros_args)
        self.latest = _Latest()
        self.node.create_subscription(UInt8MultiArray, TOPIC_APPLIED_VALVES, self._on_valves,
                                      COMMAND_QOS)
        self.node.create_subscription(Float64MultiArray, TOPIC_APPLIED_PRESSURES,
                                      self._on_pressures, COMMAND_QOS)
        self.node.create_subscription(DiagnosticArray, TOPIC_DIAGNOSTICS, self._on_diagnostics,
                                      DIAGNOSTICS_QOS)
        self._valves_type, self._pressures_type = UInt8MultiArray, Float64MultiArray
        self._qos = COMMAND_QOS
        self._valves_pub: Any = None
        self._pressures_pub: Any = None
        self.start_spinning()

    def _on_valves(self, msg: Any) -> None:
        with self.latest.lock:
            self.latest.valves = tuple(int(v) for v in msg.data)

    def _on_pressures(self, msg: Any) -> None:
        with self.latest.lock:
            self.latest.pressures = tuple(float(p) for p in msg.data)
            self.latest.pressure_count += 1

    def _on_diagnostics(self, msg: Any) -> None:
        from snake_control.nodes.actuator_status import STATUS_NAME

        for status in msg.status:
            if status.name == STATUS_NAME:
                with self.latest.lock:
                    self.latest.diagnostics = {kv.key: kv.value for kv in status.values}

    def readings(self) -> tuple[tuple[int, ...] | None, tuple[float, ...] | None]:
        with self.latest.lock:
            return self.latest.valves, self.latest.pressures

    # --- the graph ------------------------------------------------------------------------------

    def _qualified(self, info: Any) -> str:
        return f"{info.node_namespace.rstrip('/')}/{info.node_name}"

    def own_name(self) -> str:
        return f"{self.node.get_namespace().rstrip('/')}/{self.node.get_name()}"

    def other_command_publishers(self) -> list[str]:
        """Nodes other than this one that publish valve_states or pressure_setpoints."""
        mine = self.own_name()
        names = set()
        for topic in (TOPIC_VALVE_STATES, TOPIC_PRESSURE_SETPOINTS):
            resolved = self.node.resolve_topic_name(topic)
            for info in self.node.get_publishers_info_by_topic(resolved):
                if self._qualified(info) != mine:
                    names.add(self._qualified(info))
        return sorted(names)

    def bridge_nodes(self) -> list[str]:
        """Nodes that subscribe to valve_states and publish applied/pressures."""
        subs = {self._qualified(i) for i in self.node.get_subscriptions_info_by_topic(
            self.node.resolve_topic_name(TOPIC_VALVE_STATES))}
        pubs = {self._qualified(i) for i in self.node.get_publishers_info_by_topic(
            self.node.resolve_topic_name(TOPIC_APPLIED_PRESSURES))}
        return sorted(subs & pubs)

    def timeout_error(self, what: str, timeout: float) -> Exception:
        return RefusedError(f"{what} within {timeout:g} s")

    # --- commands -------------------------------------------------------------------------------

    def open_publishers(self) -> None:
        self._valves_pub = self.node.create_publisher(self._valves_type, TOPIC_VALVE_STATES,
                                                      self._qos)
        self._pressures_pub = self.node.create_publisher(self._pressures_type,
                                                         TOPIC_PRESSURE_SETPOINTS, self._qos)

    @property
    def has_publishers(self) -> bool:
        return self._valves_pub is not None

    def publish(self, cmd: Command) -> None:
        from snake_msgs_py.messages import pressures_to_msg, valves_to_msg

        if self._valves_pub is None:
            return
        self._valves_pub.publish(valves_to_msg(cmd.valves))
        self._pressures_pub.publish(pressures_to_msg(cmd.pressures_pa))

    def matched(self) -> bool:
        return (self._valves_pub is not None
                and self._valves_pub.get_subscription_count() >= 1
                and self._pressures_pub.get_subscription_count() >= 1)


def _mpa(values: Sequence[float] | None) -> str:
    if values is None:
        return "none yet"
    return " ".join(f"{n.split('_')[0]} {p / PA_PER_MPA:.3f}"
                    for n, p in zip(REGULATOR_NAMES, values, strict=False)) + " MPa"


def _bits(values: Sequence[int] | None) -> str:
    return "none yet" if values is None else "".join(str(v) for v in values)


class Routine:
    """Runs the plan on a ValveCheck, checking for other publishers all along."""

    def __init__(self, vc: ValveCheck, print_period_s: float) -> None:
        self.vc = vc
        self.print_period_s = print_period_s

    def hold(self, cmd: Command, duration_s: float,
             on_tick: Callable[[float], None] | None = None) -> None:
        """Publish `cmd` at REPEAT_HZ for `duration_s`; `on_tick(elapsed)` at print_period."""
        start = time.monotonic()
        next_print = start + self.print_period_s
        while True:
            now = time.monotonic()
            if now - start >= duration_s:
                return
            others = self.vc.other_command_publishers()
            if others:
                raise RefusedError(f"{', '.join(others)} started publishing commands: stopping")
            self.vc.publish(cmd)
            if on_tick is not None and now >= next_print:
                on_tick(now - start)
                next_print += self.print_period_s
            time.sleep(min(1.0 / REPEAT_HZ, max(0.0, start + duration_s - now)))

    def run_step(self, step: Step) -> bool:
        """One step; True if it passed (a valve: the bridge applied it; a regulator: judged)."""
        say(step.describe())
        cmd = Command(step.valves, step.pressures_pa)
        if step.kind == "regulator":
            self.hold(cmd, step.duration_s, lambda t: say(
                f"  t = {t:5.2f} s  measured {_mpa(self.vc.readings()[1])}"))
        else:
            self.hold(cmd, step.duration_s)
        valves, pressures = self.vc.readings()
        if step.kind == "valve":
            ok = valves == step.valves
            seg = step.index // 2
            reading = "none yet" if pressures is None else \
                f"{pressures[seg] / PA_PER_MPA:.3f} MPa"
            say(f"  applied valves {_bits(valves)} (commanded {_bits(step.valves)}): "
                f"{'ok' if ok else 'FAIL'}; {REGULATOR_NAMES[seg]} monitor reads {reading}")
            return ok
        if pressures is None:
            say(f"FAIL {step.name}: no measured pressures from the bridge")
            return False
        verdict = judge_regulator(step.index, step.pressures_pa[step.index], pressures)
        say(verdict.line)
        return verdict.passed

    def safe_stop(self) -> None:
        """Publish the safe state until the bridge applies it (at most 2 s)."""
        safe = Command.safe()
        deadline = time.monotonic() + 2.0
        applied = False
        while time.monotonic() < deadline:
            self.vc.publish(safe)
            valves, _ = self.vc.readings()
            if valves is not None and not any(valves):
                applied = True
                break
            time.sleep(1.0 / REPEAT_HZ)
        for _ in range(3):  # a last few, so the newest message the bridge holds is safe
            self.vc.publish(safe)
            time.sleep(0.01)
        say("valve_check: sent the safe state (every valve vented, every setpoint 0)"
            + ("" if applied else "; the bridge did not confirm it within 2 s"))


def main(argv: list[str] | None = None) -> int:
    from snake_control.nodes.runtime import catch_stop_signals, ignore_stop_signals

    argv = list(sys.argv if argv is None else argv)
    cut = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    own, ros_args = argv[1:cut], argv[cut:]
    args = build_parser().parse_args(own)
    try:
        profile = hardware_profile.load(args.hardware_profile
                                        or hardware_profile.default_path())
        test_pa, hold_s = check_options(args, profile)
    except (ProfileError, RefusedError) as exc:
        print(f"valve_check: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    catch_stop_signals()
    vc: ValveCheck | None = None
    routine: Routine | None = None
    code = 0
    try:
        vc = ValveCheck(ros_args)
        routine = Routine(vc, args.print_period)
        topics = (vc.node.resolve_topic_name(TOPIC_VALVE_STATES),
                  vc.node.resolve_topic_name(TOPIC_APPLIED_PRESSURES))
        vc.wait_for(lambda: bool(vc.bridge_nodes()), args.discovery_timeout,
                    f"no bridge (a node subscribing to {topics[0]} and publishing {topics[1]}) "
                    "appeared")
        vc.wait_for(lambda: vc.latest.pressure_count > 0, args.discovery_timeout,
                    f"the bridge ({', '.join(vc.bridge_nodes())}) published no applied/pressures "
                    "(is its link up? see /diagnostics)")
        vc.wait_for(lambda: vc.latest.diagnostics is not None, args.discovery_timeout,
                    "no actuator report on /diagnostics")
        refuse_if_commanded(vc)
        vc.open_publishers()
        vc.wait_for(vc.matched, args.discovery_timeout, "the bridge did not match our publishers")
        say(f"valve_check: bridge {', '.join(vc.bridge_nodes())}; profile {profile.source} "
            f"({profile.regulator_model}); test pressure {test_pa / PA_PER_MPA:.3f} MPa; "
            f"valves {args.valve_time:g} s each, regulators {hold_s:g} s each")
        results = [(step, routine.run_step(step)) for step in
                   plan(test_pa, args.valve_time, hold_s)]
        valves_ok = sum(ok for s, ok in results if s.kind == "valve")
        regs_ok = sum(ok for s, ok in results if s.kind == "regulator")
        n_valves = sum(s.kind == "valve" for s, _ in results)
        n_regs = sum(s.kind == "regulator" for s, _ in results)
        routine.safe_stop()
        routine = None
        passed = valves_ok == n_valves and regs_ok == n_regs
        say(f"valve_check: {'PASS' if passed else 'FAIL'}: {regs_ok} of {n_regs} regulators "
            f"passed, {valves_ok} of {n_valves} valves applied")
        code = 0 if passed else EXIT_FAILED
    except RefusedError as exc:
        print(f"valve_check: {exc}", file=sys.stderr)
        code = EXIT_REFUSED
    except KeyboardInterrupt:
        print("valve_check: interrupted", file=sys.stderr)
        code = EXIT_INTERRUPTED
    finally:
        ignore_stop_signals()
        if routine is not None and vc is not None and vc.has_publishers:
            routine.safe_stop()
        if vc is not None:
            vc.close()
    return code
