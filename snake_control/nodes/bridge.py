"""The hardware bridge: `ros2 run snake_control bridge --ros-args -p port:=/dev/ttyACM0`.

Subscribes to the gait's `valve_states` and `pressure_setpoints`, refuses (logs, counts, never
sends) a malformed message or a setpoint outside the hardware profile's regulator range, and
streams the command to the Uno firmware through snake_control.hardware.serial_link. Publishes
`applied/valve_states` (the valves the firmware applies), `applied/pressures` and /diagnostics
through snake_control.nodes.actuator_status, exactly as the simulation node does.

`applied/pressures` are the MEASURED pressures: the regulators' monitor outputs, read by the
firmware's ADC and carried in every STATUS, converted to pascals through the profile's monitor
range (HardwareProfile.monitor_pa; one ADC count is about 1.1 kPa on an ITV2050), clipped at 0.
snake_control.hardware.pressure_monitor compares them with the setpoints the firmware applies:
a reading off its setpoint by more than max(10 %, 0.02 MPa) for longer than the profile's
`settling_time_s` + 1 s (a lost supply, a leak, an unplugged regulator; or a reading that stays up
while vented) turns /diagnostics to WARN, at once, with a message naming the regulator, the
setpoint and the reading; the keys `setpoint MPa` and `measured MPa` carry all three of each.

A lost port is reported and reconnected with backoff; on shutdown the last frame sent is the
safe state. A firmware whose READY max_signal is below the highest signal the profile may
command (a build for another regulator or limit, PROTOCOL.md) gets only the safe state, and
/diagnostics says ERROR.

Parameters: `PARAMETERS` below, the one declaration (docs/parameters.md is generated from it);
all read at start only.

Freshness: the stack's one rule (snake_msgs_py.command.LatestCommand): the command streamed is
valid only until the older of its two halves is 0.5 s old, on the link's own clock.
"""

from __future__ import annotations

import queue
import time

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import ParameterDescriptor
from std_msgs.msg import Float64MultiArray, UInt8MultiArray

from snake_control.hardware import profile as hardware_profile
from snake_control.hardware.pressure_monitor import PressureMonitor
from snake_control.hardware.profile import HardwareProfile, ProfileError, SetpointOutOfRangeError
from snake_control.hardware.protocol import FLAG_CLAMPED, PROTOCOL_VERSION, ReadyFrame, StatusFrame
from snake_control.hardware.serial_link import LinkConfig, LinkEvent, LinkState, SerialLink
from snake_control.nodes.actuator_status import LINK_CONNECTING, LINK_DOWN, LINK_UP, ActuatorStatus
from snake_control.nodes.parameters import ParameterTable, ParamSpec, declare, described
from snake_control.nodes.runtime import StackNode, StartupError, run_node
from snake_msgs_py.command import LatestCommand
from snake_msgs_py.contract import PA_PER_MPA, TOPIC_PRESSURE_SETPOINTS, TOPIC_VALVE_STATES
from snake_msgs_py.messages import (
    COMMAND_QOS,
    MalformedCommand,
    pressures_from_msg,
    valves_from_msg,
)

NODE_NAME = "bridge"
_LINK_STATES = {LinkState.UP: LINK_UP, LinkState.DOWN: LINK_DOWN,
                LinkState.CONNECTING: LINK_CONNECTING}
NO_FIRMWARE = "unknown (no READY yet)"
LINK_DOWN_FIRMWARE = "unknown (link down)"
DIAGNOSTICS_PERIOD_RANGE_S = (0.05, 60.0)
BOOT_WAIT_RANGE_S = (0.0, 10.0)
#: The firmware vents after 250 ms without a command: 5 Hz is the slowest useful stream.
COMMAND_RATE_RANGE_HZ = (5.0, 500.0)

PARAMETERS = ParameterTable(
    node=NODE_NAME,
    title="Hardware bridge parameters (`bridge`)",
    intro="""\
Every parameter of the bridge is read at start only (read-only at run time). The bridge checks
the values itself at start: a value outside its range stops it with exit code 2 and a one-line
error naming the value and the range. `0` or an empty string means the hardware profile's value.""",
    specs=(
        ParamSpec("hardware_profile", "",
                  "a `config/hardware_*.yaml` file (empty: the ITV2050 profile)",
                  read_only=True, node_checks=True),
        ParamSpec("port", "", "serial port (empty: the profile's `serial.port`)",
                  read_only=True, node_checks=True),
        ParamSpec("baud", 0, "serial baud rate (0: the profile's `serial.baud`)",
                  allowed="0 or one of " + ", ".join(map(str, hardware_profile.STANDARD_BAUDS)),
                  read_only=True, node_checks=True),
        ParamSpec("command_rate_hz", 0.0,
                  "steady command rate, the firmware's heartbeat (0.0: the profile's "
                  "`serial.command_rate_hz`, 50)", unit="Hz", low=COMMAND_RATE_RANGE_HZ[0],
                  high=COMMAND_RATE_RANGE_HZ[1], allowed="0.0, or 5 to 500 Hz",
                  read_only=True, node_checks=True),
        ParamSpec("hardware_id", "snake_uno", "hardware_id in /diagnostics", read_only=True,
                  node_checks=True),
        ParamSpec("diagnostics_period_s", 1.0, "period of /diagnostics", unit="s",
                  low=DIAGNOSTICS_PERIOD_RANGE_S[0], high=DIAGNOSTICS_PERIOD_RANGE_S[1],
                  read_only=True, node_checks=True),
        ParamSpec("boot_wait_s", 2.0,
                  "after opening the port, listen this long for the READY a real Uno sends "
                  "after its DTR reset and bootloader, before the first HELLO; 0 for a board "
                  "(or the simulator) that does not reset on open", unit="s",
                  low=BOOT_WAIT_RANGE_S[0], high=BOOT_WAIT_RANGE_S[1], read_only=True,
                  node_checks=True),
    ),
)


class _BridgeStatus(ActuatorStatus):
    """ActuatorStatus that reads the link's state at every report (not only on link events),
    reports a firmware/profile mismatch as ERROR and a pressure fault as WARN."""

    link_source: SerialLink | None = None
    mismatch: str | None = None
    #: PressureMonitor.summary() of the latest STATUS; "" when every regulator is on target.
    pressure_fault: str = ""

    def status(self) -> DiagnosticStatus:
        if self.link_source is not None:
            self.set_link(_LINK_STATES[self.link_source.state])
        report = super().status()
        if self.mismatch is not None and self.link == LINK_UP:
            report.level, report.message = DiagnosticStatus.ERROR, self.mismatch
        elif self.pressure_fault and self.link == LINK_UP:
            if report.level == DiagnosticStatus.OK:
                report.level, report.message = DiagnosticStatus.WARN, self.pressure_fault
            elif report.level == DiagnosticStatus.WARN:
                report.message = f"{report.message}; {self.pressure_fault}"
        return report


class BridgeNode(StackNode):
    """Wires topics and parameters to a SerialLink; the logic lives in the pure modules."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self._log = self.get_logger()  # type: ignore[no-untyped-call]
        declared = declare(self, PARAMETERS)  # StartupError for a refused value
        path, port, baud, rate = (declared["hardware_profile"], declared["port"],
                                  declared["baud"], declared["command_rate_hz"])
        hardware_id, diag_period, boot_wait = (declared["hardware_id"],
                                               declared["diagnostics_period_s"],
                                               declared["boot_wait_s"])
        for name, value, (low, high) in (
                ("diagnostics_period_s", diag_period, DIAGNOSTICS_PERIOD_RANGE_S),
                ("boot_wait_s", boot_wait, BOOT_WAIT_RANGE_S)):
            if not low <= float(value) <= high:
                raise StartupError(f"{name} = {value:g} s refused: allowed is {low:g} to "
                                   f"{high:g} s")
        try:
            self.profile: HardwareProfile = hardware_profile.load(
                path or hardware_profile.default_path())
        except ProfileError as exc:
            raise StartupError(str(exc)) from None
        rate = float(rate) or self.profile.command_rate_hz
        low, high = COMMAND_RATE_RANGE_HZ
        if not low <= rate <= high:
            raise StartupError(f"command_rate_hz = {rate:g} Hz refused: allowed is {low:g} to "
                               f"{high:g} Hz (the firmware vents after 250 ms without a command)")
        baud = int(baud) or self.profile.baud
        if baud not in hardware_profile.STANDARD_BAUDS:
            raise StartupError(f"baud = {baud}; allowed: one of "
                               f"{list(hardware_profile.STANDARD_BAUDS)} (the firmware's is "
                               "115200 unless built with make BAUD=...)")
        self.link_config = LinkConfig(port=str(port) or self.profile.port, baud=baud,
                                      command_period_s=1.0 / rate, boot_wait_s=float(boot_wait),
                                      required_max_signal=self.profile.max_signal)
        self.status = _BridgeStatus(self, hardware_id=str(hardware_id),
                                    firmware_version=NO_FIRMWARE,
                                    diagnostics_period_s=float(diag_period))
        self.status.extra_values.update({
            "port": self.link_config.port,
            "regulator": self.profile.regulator_model,
            "max setpoint Pa": f"{self.profile.max_setpoint_pa:g}",
        })
        self.pressure_monitor = PressureMonitor(self.profile.settling_time_s)
        self._fault_regulators: set[str] = set()
        self.status.extra_values["pressure check"] = "ok"
        # Receive times and the link's expiry on one clock: the freshness rule (LatestCommand).
        self._link_clock = time.monotonic
        self._command = LatestCommand(self._link_clock)
        # Link thread -> executor: statuses and events, delivered through a guard condition.
        self._inbox: queue.SimpleQueue[StatusFrame | LinkEvent] = queue.SimpleQueue()
        self._wake = self.create_guard_condition(self._drain_inbox)
        self._logged_mismatch: set[str] = set()
        self._warned_loose_clamp = False
        self.create_subscription(UInt8MultiArray, TOPIC_VALVE_STATES, self._on_valves,
                                 COMMAND_QOS)
        self.create_subscription(Float64MultiArray, TOPIC_PRESSURE_SETPOINTS, self._on_pressures,
                                 COMMAND_QOS)
        self.link = SerialLink(self.link_config, on_status=self._from_link,
                               on_event=self._from_link, clock=self._link_clock)
        self.status.link_source = self.link
        self.link.start()
        self._log.info(
            f"bridge to {self.link_config.port} at {self.link_config.baud} baud, "
            f"{rate:g} Hz, profile {self.profile.source} ({self.profile.regulator_model}, "
            f"setpoints 0 or {self.profile.pressure_min_pa:g}-{self.profile.max_setpoint_pa:g} Pa)")

    # --- topics -> link ---------------------------------------------------------------------

    def _on_valves(self, msg: UInt8MultiArray) -> None:
        try:
            valves = valves_from_msg(msg)
        except MalformedCommand as exc:
            self.status.command_refused(exc.kind, str(exc))
            return
        self.status.command_accepted()
        self._command.receive_valves(valves)
        self._push()

    def _on_pressures(self, msg: Float64MultiArray) -> None:
        try:
            pressures = self.profile.check_setpoints(
                pressures_from_msg(msg, self.profile.max_setpoint_pa))
        except MalformedCommand as exc:
            self.status.command_refused(exc.kind, self._explain(str(exc)))
            return
        except SetpointOutOfRangeError as exc:
            self.status.command_refused(exc.kind, str(exc))
            return
        self.status.command_accepted()
        self._command.receive_pressures(pressures)
        self._push()

    def _explain(self, reason: str) -> str:
        return f"{reason} ({self.profile.regulator_model} profile {self.profile.source})"

    def _push(self) -> None:
        """Stream the newest command until its older half is stale (LatestCommand), or the safe
        state."""
        cmd, valid_for_s = self._command.to_apply()
        signals = [self.profile.to_signal(p) for p in cmd.pressures_pa]
        self.link.set_command(cmd.valves, signals, valid_for_s=valid_for_s)

    def describe_parameter(self, name: str) -> ParameterDescriptor:
        """The declared descriptor, with the range the bridge checks itself (for tools)."""
        return self.describe_parameters([name])[0]

    def describe_parameters(self, names: list[str]) -> list[ParameterDescriptor]:
        return described(self, PARAMETERS, names)

    # --- link -> topics -------------------------------------------------------------------------

    def _from_link(self, item: StatusFrame | LinkEvent) -> None:
        """Called in the link thread: hand over to the executor."""
        self._inbox.put(item)
        self._wake.trigger()  # type: ignore[no-untyped-call]

    def _drain_inbox(self) -> None:
        while True:
            try:
                item = self._inbox.get_nowait()
            except queue.Empty:
                break
            if isinstance(item, LinkEvent):
                self._on_event(item)
            else:
                self._on_status(item)
        link = _LINK_STATES[self.link.state]
        if link != self.status.link:  # a change is reported at once: callers wait for "up"
            self.status.set_link(link)
            self.status.publish_diagnostics()

    def _on_event(self, event: LinkEvent) -> None:
        log = self._log
        if event.kind == "mismatch":
            if event.ready is not None:
                self._mismatch(event.ready)
            return
        if event.kind in ("opened", "ready"):
            log.info(event.message)
        else:
            log.warning(event.message)
        if event.kind in ("ready", "firmware_reset") and event.ready is not None:
            ready = event.ready
            self.status.firmware_version = (f"{ready.firmware_version_str} "
                                            f"(protocol {PROTOCOL_VERSION})")
            self.status.extra_values["firmware max signal"] = str(ready.max_signal)
            self.status.extra_values["firmware clamp Pa"] = \
                f"{self.profile.from_signal(ready.max_signal):.0f}"
            self.status.mismatch = None
            if ready.max_signal > self.profile.max_signal + 1 and not self._warned_loose_clamp:
                # Not refused: a profile may lower its limit below the firmware's clamp. But the
                # firmware's last line of defence is then looser than the profile says.
                self._warned_loose_clamp = True
                log.warning(
                    f"the firmware clamps at {self.profile.from_signal(ready.max_signal):.0f} Pa "
                    f"in this profile's scale, above the profile's limit of "
                    f"{self.profile.max_setpoint_pa:g} Pa: the bridge keeps to the profile, but "
                    "check the firmware build (make REGULATOR=...) matches the regulator")
        if event.kind in ("lost", "no_ready", "firmware_reset"):
            # a new link or a reset chip: every regulator gets its settling time again
            self.pressure_monitor = PressureMonitor(self.profile.settling_time_s)
            self.status.pressure_fault = ""
        if event.kind in ("lost", "no_ready"):
            self.status.firmware_version = LINK_DOWN_FIRMWARE
            self.status.extra_values.pop("firmware max signal", None)
            self.status.extra_values.pop("firmware clamp Pa", None)

    def _mismatch(self, ready: ReadyFrame) -> None:
        """READY from a firmware that clamps below what this profile may command: stay safe."""
        text = (f"firmware/profile mismatch: the firmware clamps at signal {ready.max_signal} "
                f"({self.profile.from_signal(ready.max_signal):.0f} Pa in this profile's scale) "
                f"but the {self.profile.regulator_model} profile ({self.profile.source}) may "
                f"command up to {self.profile.max_setpoint_pa:g} Pa (signal "
                f"{self.profile.max_signal}); build the firmware for this regulator "
                "(make -C firmware REGULATOR=...) or fix the profile. Sending only the safe state")
        self.status.mismatch = text
        if text not in self._logged_mismatch:  # once, not at every reconnect
            self._logged_mismatch.add(text)
            self._log.error(text)

    def _on_status(self, frame: StatusFrame) -> None:
        self.status.set_watchdog(frame.watchdog_tripped)
        setpoints = [self.profile.from_signal(s) for s in frame.signals]
        measured = [self.profile.monitor_pa(c) for c in frame.monitor_counts]
        self.status.applied(frame.valves, measured)  # clipped at 0 there
        self._check_pressures(setpoints, measured)
        host = self.link.decoder_counters
        self.status.extra_values.update({
            "firmware good frames": str(frame.good_frames),
            "firmware crc errors": str(frame.crc_errors),
            "firmware framing errors": str(frame.framing_errors),
            "firmware overruns": str(frame.overruns),
            "firmware rejected frames": str(frame.rejected),
            "firmware uptime s": f"{frame.uptime_ms / 1000:.3f}",
            "firmware clamped": "yes" if frame.flags & FLAG_CLAMPED else "no",
            "host crc errors": str(host.crc_errors),
            "host framing errors": str(host.framing_errors),
            "reconnects": str(self.link.counters.reconnects),
            "firmware resets": str(self.link.counters.firmware_resets),
        })

    def _check_pressures(self, setpoints: list[float], measured: list[float]) -> None:
        """Feed the pressure monitor; a new or changed fault is reported at once."""
        self.pressure_monitor.update(time.monotonic(), setpoints, measured)
        fault = self.pressure_monitor.summary()
        self.status.extra_values.update({
            "setpoint MPa": " ".join(f"{p / PA_PER_MPA:.3f}" for p in setpoints),
            "measured MPa": " ".join(f"{max(0.0, p) / PA_PER_MPA:.3f}" for p in measured),
            "pressure check": fault or "ok",
        })
        if fault != self.status.pressure_fault:
            changed_regulators = {f.regulator for f in self.pressure_monitor.faults} != \
                self._fault_regulators
            self._fault_regulators = {f.regulator for f in self.pressure_monitor.faults}
            self.status.pressure_fault = fault
            if changed_regulators:
                if fault:
                    self._log.warning(f"pressure check: {fault}")
                else:
                    self._log.info("pressure check: every regulator on target again")
                self.status.publish_diagnostics()

    def on_exit(self) -> None:
        """Ctrl-C/SIGTERM: the last frame written is the safe state, then the port closes."""
        self.link.close(send_safe=True)
        self._log.info("sent the safe state and closed the port")

    def destroy_node(self) -> None:
        self.link.close(send_safe=True)  # no-op after on_exit; covers an exit without it
        super().destroy_node()  # type: ignore[no-untyped-call]


def main(argv: list[str] | None = None) -> int:
    return run_node(argv, BridgeNode)
