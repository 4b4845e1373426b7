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
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from snake_control.cli_util import say
from snake_control.hardware import profile as hardware_profile
from snake_control.hardware.commissioning import (
    RefusedError,
    Routine,
    check_options,
    plan,
    refusal_from_report,
)
from snake_control.hardware.profile import ProfileError
from snake_control.nodes.threaded_node import ThreadedNode
from snake_msgs_py.command import Command
from snake_msgs_py.contract import (
    PA_PER_MPA,
    TOPIC_APPLIED_PRESSURES,
    TOPIC_APPLIED_VALVES,
    TOPIC_PRESSURE_SETPOINTS,
    TOPIC_VALVE_STATES,
)

NODE_NAME = "valve_check"
EXIT_FAILED, EXIT_REFUSED, EXIT_INTERRUPTED = 1, 2, 130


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
        report = dict(vc.latest.diagnostics or {})
    why = refusal_from_report(report)
    if why is not None:
        raise RefusedError(why)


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


def main(argv: list[str] | None = None) -> int:
    from snake_control.nodes.runtime import catch_stop_signals, ignore_stop_signals

    argv = list(sys.argv if argv is None else argv)
    cut = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    own, ros_args = argv[1:cut], argv[cut:]
    args = build_parser().parse_args(own)
    try:
        profile = hardware_profile.load(args.hardware_profile
                                        or hardware_profile.default_path())
        test_pa, hold_s = check_options(args.pressure, args.valve_time, args.regulator_time,
                                        args.print_period, args.discovery_timeout, profile)
    except (ProfileError, RefusedError) as exc:
        print(f"valve_check: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    catch_stop_signals()
    vc: ValveCheck | None = None
    routine: Routine | None = None
    code = 0
    try:
        vc = ValveCheck(ros_args)
        routine = Routine(vc, args.print_period, say)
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
        passed, line = routine.run(plan(test_pa, args.valve_time, hold_s))
        routine = None  # its safe state is out
        say(line)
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
