"""Firmware in the loop with the real bridge node: gait (or a probe) -> DDS -> bridge -> pyserial
-> pty -> the compiled firmware in simavr (throttled to real time) -> pin and duty reports.
"""

from __future__ import annotations

import itertools
import math
import os
import signal
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from snake_control.hardware import profile as hardware_profile
from snake_control.hardware import protocol as P  # noqa: N812 - short name for a codec used everywhere
from tests.support import firmware_harness as fh
from tests.support import rosproc

pytestmark = [pytest.mark.firmware, pytest.mark.ros]
fh.skip_without_toolchain()

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from std_msgs.msg import Float64MultiArray, UInt8MultiArray  # noqa: E402

from snake_msgs_py.messages import COMMAND_QOS, pressures_to_msg, valves_to_msg  # noqa: E402

PROFILE = hardware_profile.load()
CONFIG = Path(__file__).resolve().parents[2] / "config"
VALVES = PROFILE.valve_pins
REGS = PROFILE.regulator_pins
SAFE = (0,) * 6


@pytest.fixture(scope="module")
def built() -> tuple[Path, Path]:
    return fh.build()


@pytest.fixture
def uno(built: tuple[Path, Path], tmp_path: Path) -> Iterator[fh.FirmwareHarness]:
    elf, harness = built
    h = fh.FirmwareHarness(elf, harness, tmp_path / "ttyUNO", realtime=True).start()
    yield h
    h.stop()


def _bridge(procs: rosproc.ProcessGroup, link: Path, *params: str) -> rosproc.NodeProcess:
    # boot_wait_s 0: the simulated board does not reset when the port opens.
    args = ["-p", f"port:={link}", "-p", "diagnostics_period_s:=0.2", "-p", "boot_wait_s:=0.0",
            "-p", f"hardware_profile:={CONFIG / 'hardware_itv2050.yaml'}"]
    for p in params:
        args += ["-p", p]
    return procs.executable("bridge", *args)


class Commander:
    """Publishes a command from the probe at 20 Hz, as a gait would; `set` changes it."""

    def __init__(self, probe: rosproc.Probe) -> None:
        self.valves_pub = probe.publisher("valve_states", UInt8MultiArray, COMMAND_QOS)
        self.pressures_pub = probe.publisher("pressure_setpoints", Float64MultiArray, COMMAND_QOS)
        self.msgs: tuple[Any, Any] | None = None
        probe.wait_for_matched(self.valves_pub)
        probe.wait_for_matched(self.pressures_pub)
        self.timer = probe.node.create_timer(0.05, self._tick)

    def set(self, valves: Any, pressures: Any) -> None:
        self.msgs = (valves, pressures)
        self._tick()

    def _tick(self) -> None:
        if self.msgs is not None:
            self.valves_pub.publish(self.msgs[0])
            self.pressures_pub.publish(self.msgs[1])


def _diag(rec: rosproc.Recorder) -> dict[str, str]:
    msg = rec.last()
    return {} if msg is None else _values(msg)


def _values(msg: Any) -> dict[str, str]:
    return {kv.key: kv.value for kv in msg.status[0].values}


def _has(valves: tuple[int, ...], duties: tuple[int, ...] | None = None
         ) -> Callable[[list[fh.Event]], bool]:
    def check(ev: list[fh.Event]) -> bool:
        return fh.valves_now(ev, VALVES) == valves and (
            duties is None or tuple(fh.duty_now(ev, p) for p in REGS) == duties)
    return check


def _duty(p_pa: float) -> int:
    return P.duty_of_signal(PROFILE.to_signal(p_pa))


def _dedup(seq: list[tuple[int, ...]]) -> list[tuple[int, ...]]:
    return [s for i, s in enumerate(seq) if i == 0 or s != seq[i - 1]]


#: The forward gait's six states in order (valves tail_left, tail_right, middle_left, ...):
#: each edge switches one segment's pair, the segments in turn with the 33 % lag.
FORWARD_CYCLE = [(1, 0, 0, 1, 1, 0), (0, 1, 0, 1, 1, 0), (0, 1, 1, 0, 1, 0),
                 (0, 1, 1, 0, 0, 1), (1, 0, 1, 0, 0, 1), (1, 0, 0, 1, 0, 1)]


def test_gait_pattern_reaches_the_pins(uno: fh.FirmwareHarness, procs: rosproc.ProcessGroup,
                                       probe: rosproc.Probe) -> None:
    gait_valves = probe.record("valve_states", UInt8MultiArray, COMMAND_QOS)
    applied = probe.record("applied/valve_states", UInt8MultiArray, COMMAND_QOS)
    bridge = _bridge(procs, uno.link)
    probe.wait_for_subscribers("valve_states")
    procs.executable("gait", "-p", "period:=1.0", "-p", "pressure:=0.55")
    probe.wait_for_messages(gait_valves, 1)
    # Six changes of the pattern on the pins, then compare with what the gait published.
    uno.wait_until(lambda ev: len(_dedup([s for _, s in fh.valve_timeline(ev, VALVES)])) >= 8,
                   20.0, "the pattern to change 8 times on the pins")
    events = uno.snapshot()
    pins = _dedup([s for _, s in fh.valve_timeline(events, VALVES)])
    published = _dedup([tuple(int(v) for v in m.data) for m in gait_valves.messages()])
    assert len(set(pins)) >= 3, pins
    # The pins follow the gait's cycle of six states, in its order. The bridge sends the newest
    # command at its own rate, and a starved gait publishes the state of the time it wakes at,
    # so on a loaded machine a state can be skipped: each change is one or two steps on.
    cycle = FORWARD_CYCLE
    assert set(published) - {SAFE} <= set(cycle), published
    # (a vent by the firmware's own watchdog, a stalled host's, is left out)
    shown = _dedup([p for p in pins[1:] if p != SAFE])
    steps = [(cycle.index(b) - cycle.index(a)) % 6 if a in cycle and b in cycle else -1
             for a, b in itertools.pairwise(shown)]
    assert all(s in (1, 2) for s in steps) and steps.count(1) > steps.count(2), \
        f"pins {pins} do not follow the gait's cycle {cycle}: steps {steps}"
    # Every regulator output at the duty the profile maps 0.55 MPa to.
    assert all(fh.duty_now(events, p) == _duty(0.55e6) for p in REGS), \
        [fh.duty_now(events, p) for p in REGS]
    # The bridge reports what the firmware applied: the gait's states (or the safe state).
    rosproc.wait_for(lambda: len({tuple(m.data) for m in applied.messages()}) >= 3, 10.0,
                     "3 distinct states on applied/valve_states")
    reported = {tuple(int(v) for v in m.data) for m in applied.messages()}
    gait_states = {tuple(int(v) for v in m.data) for m in gait_valves.messages()}
    assert reported <= gait_states | {SAFE}, (reported, gait_states, bridge.output())


def test_sigkill_of_the_bridge_vents_within_250_ms(uno: fh.FirmwareHarness,
                                                  procs: rosproc.ProcessGroup,
                                                  probe: rosproc.Probe) -> None:
    bridge = _bridge(procs, uno.link)
    cmd = Commander(probe)
    pattern = (1, 0, 0, 1, 1, 0)
    cmd.set(valves_to_msg(pattern), pressures_to_msg([0.5e6, 0.5e6, 0.5e6]))
    uno.wait_until(_has(pattern, (_duty(0.5e6),) * 3), 15.0, "the pattern on the pins")
    os.kill(bridge.pid, signal.SIGKILL)
    bridge.wait(10)
    events = uno.wait_until(_has(SAFE, (0, 0, 0)), 5.0, "the safe state after SIGKILL")
    rosproc.shm_clean()
    t_safe = fh.valve_timeline(events, VALVES)[-1][0]
    t_last = max(e.t_ns for e in events if e.kind == "delim" and e.t_ns < t_safe)
    assert 200e6 <= t_safe - t_last <= 250e6, f"vented {(t_safe - t_last) / 1e6:.1f} ms after"


def test_shutdown_sends_the_safe_state(uno: fh.FirmwareHarness, procs: rosproc.ProcessGroup,
                                       probe: rosproc.Probe) -> None:
    bridge = _bridge(procs, uno.link)
    cmd = Commander(probe)
    pattern = (0, 1, 1, 0, 0, 1)
    cmd.set(valves_to_msg(pattern), pressures_to_msg([0.4e6, 0.0, 0.6e6]))
    uno.wait_until(_has(pattern, (_duty(0.4e6), 0, _duty(0.6e6))), 15.0, "the pattern")
    assert bridge.stop(timeout=30) == 0, bridge.output()
    # Every byte the bridge wrote is in the pty before its exit: once the firmware answers a
    # HELLO written after them, it has applied each of its frames; the harness stopped then
    # has printed all it saw, so the record is whole.
    client = fh.RawClient(uno.link)
    try:
        client.write(P.encode(P.HelloFrame(0)))  # one HELLO: its delimiter is our last byte
        client.wait_frame(P.ReadyFrame, lambda f: True, 10.0, "READY after the bridge's bytes")
        ours = client.sent.count(0)  # our delimiters: the last ones recorded
    finally:
        client.close()
    assert uno.stop() == 0
    events = uno.snapshot()
    timeline = fh.valve_timeline(events, VALVES)
    assert timeline and timeline[-1][1] == SAFE, timeline[-3:]
    assert all(fh.duty_now(events, p) == 0 for p in REGS), [fh.duty_now(events, p) for p in REGS]
    # The last frame the bridge wrote is the safe state. Either it vented the pins itself (a
    # frame ends right before the vent), or a stall of the loaded bridge let the firmware's
    # 250 ms watchdog vent first and the safe frame came after: then the bridge wrote a frame
    # after the vent, and the pins, safe to the end of the record, stayed safe through it.
    t_safe = timeline[-1][0]
    delims = [e.t_ns for e in events if e.kind == "delim"]
    bridge_delims = delims[:len(delims) - ours]
    t_before = max(t for t in bridge_delims if t < t_safe)
    by_frame = t_safe - t_before < 20e6
    assert by_frame or any(t > t_safe for t in bridge_delims), \
        "vented by the watchdog and no frame after it: the bridge sent no safe frame"
    assert "sent the safe state" in bridge.stderr() + bridge.stdout()


def test_unplug_and_replug_resumes(built: tuple[Path, Path], tmp_path: Path,
                                   procs: rosproc.ProcessGroup, probe: rosproc.Probe) -> None:
    elf, harness = built
    link = tmp_path / "ttyUNO"
    diag = probe.record("/diagnostics", DiagnosticArray, COMMAND_QOS)
    first = fh.FirmwareHarness(elf, harness, link, realtime=True).start()
    second: fh.FirmwareHarness | None = None
    try:
        bridge = _bridge(procs, link)
        cmd = Commander(probe)
        pattern = (1, 1, 0, 0, 1, 1)
        cmd.set(valves_to_msg(pattern), pressures_to_msg([0.45e6] * 3))
        first.wait_until(_has(pattern), 15.0, "the pattern on the first board")
        assert first.stop() == 0
        stopped_at = len(diag)

        def down_for_a_while() -> bool:
            # Eight reports in a row (1.6 s, past the longest 1 s retry backoff) all say the
            # link is down, at ERROR, with no firmware version: the report follows the link's
            # state at every period, not only at link events.
            after = diag.messages()[stopped_at:]
            return len(after) >= 8 and all(
                _values(m).get("link") == "down" and m.status[0].level == DiagnosticStatus.ERROR
                and _values(m).get("firmware version") == "unknown (link down)"
                for m in after[-8:])

        rosproc.wait_for(down_for_a_while, 30.0, "/diagnostics to keep reporting the link down")
        assert bridge.alive()
        second = fh.FirmwareHarness(elf, harness, link, realtime=True).start()
        # Resumes without a restart. How fast (the backoff's 1 s at most, plus the handshake)
        # is a property of an unloaded machine, not asserted here.
        second.wait_until(_has(pattern, (_duty(0.45e6),) * 3), 30.0, "the resumed pattern")
        rosproc.wait_for(lambda: _diag(diag).get("link") == "up"
                         and int(_diag(diag).get("reconnects", "0")) >= 1, 30.0,
                         "/diagnostics to report the link up again")
        assert bridge.alive(), "the bridge must not need a restart"
        assert "lost" in bridge.stderr()
    finally:
        first.stop()
        if second is not None:
            second.stop()


def test_refused_setpoints_and_malformed_messages_never_reach_the_pins(
        uno: fh.FirmwareHarness, procs: rosproc.ProcessGroup, probe: rosproc.Probe) -> None:
    diag = probe.record("/diagnostics", DiagnosticArray, COMMAND_QOS)
    bridge = _bridge(procs, uno.link)
    cmd = Commander(probe)
    good = (1, 0, 1, 0, 1, 0)
    cmd.set(valves_to_msg(good), pressures_to_msg([0.4e6] * 3))
    uno.wait_until(_has(good, (_duty(0.4e6),) * 3), 15.0, "the valid command")
    # Each refused message would show on the pins if it leaked: a value below the regulator's
    # minimum that still maps to duty 1, values above the limit (duty 184 after the firmware's
    # clamp), and in every message valid 0.3 MPa tracers (duty 85) on the other channels.
    tracer = 0.3e6
    assert P.duty_of_signal(PROFILE.to_signal(4900.0)) == 1
    assert _duty(tracer) not in (0, _duty(0.4e6))
    bad_pressures: list[list[float]] = [[4900.0, tracer, tracer], [tracer, 0.7e6, tracer],
                                        [tracer, math.nan, tracer], [tracer, tracer],
                                        [-5.0, tracer, tracer], [tracer, tracer, 2.0e6]]
    for values in bad_pressures:
        msg = Float64MultiArray()
        msg.data = values
        cmd.pressures_pub.publish(msg)
    bad_valves: list[list[int]] = [[1, 0, 2, 0, 1, 0], [1, 1, 1, 1, 1], [1, 1, 1, 1, 1, 1, 1]]
    for bad in bad_valves:
        vmsg = UInt8MultiArray()
        vmsg.data = bad
        cmd.valves_pub.publish(vmsg)
    rosproc.wait_for(lambda: int(_diag(diag).get("commands refused", "0")) >= 9, 10.0,
                     "9 refusals in /diagnostics")
    d = _diag(diag)
    assert int(d["refused pressure_setpoints out of range"]) >= 4
    assert int(d["refused valve_states wrong length"]) == 2
    events = uno.snapshot()
    assert {s for _, s in fh.valve_timeline(events, VALVES)} <= {good, SAFE}
    for pin in REGS:
        assert {e.value for e in events if e.kind == "duty" and e.pin == pin} <= {0, _duty(0.4e6)}
    log = bridge.stderr()
    assert "tail_regulator = 4900 Pa is outside the range of the SMC ITV2050-312L" in log
    assert "allowed 0 (vent) or 5000 to 650000 Pa" in log


def test_itv2010_profile_refuses_the_papers_pressure(tmp_path: Path,
                                                     procs: rosproc.ProcessGroup,
                                                     probe: rosproc.Probe) -> None:
    itv2010 = hardware_profile.load(CONFIG / "hardware_itv2010.yaml")
    elf, harness = fh.build(regulator="itv2010")  # the firmware built for this regulator
    uno = fh.FirmwareHarness(elf, harness, tmp_path / "ttyUNO", realtime=True).start()
    try:
        _itv2010_refuses(uno, procs, probe, itv2010)
    finally:
        uno.stop()


def _itv2010_refuses(uno: fh.FirmwareHarness, procs: rosproc.ProcessGroup, probe: rosproc.Probe,
                     itv2010: hardware_profile.HardwareProfile) -> None:
    bridge = _bridge(procs, uno.link, f"hardware_profile:={CONFIG / 'hardware_itv2010.yaml'}")
    cmd = Commander(probe)
    pattern = (1, 0, 0, 0, 0, 1)
    refusal = "0 to 100000 Pa (SMC ITV2010-312L"
    # Repeated at 20 Hz until the bridge has refused it: a bridge still starting (or starved)
    # takes only the newest messages, and 0.4 MPa must have been one of them.
    cmd.set(valves_to_msg(pattern), pressures_to_msg([0.4e6] * 3))
    rosproc.wait_for(lambda: refusal in bridge.stderr(), 30.0, "the bridge's refusal of 0.4 MPa")
    cmd.set(valves_to_msg(pattern), pressures_to_msg([0.05e6] * 3))
    duty = P.duty_of_signal(itv2010.to_signal(0.05e6))
    events = uno.wait_until(_has(pattern, (duty,) * 3), 15.0, "0.05 MPa through the ITV2010 map")
    for pin in REGS:
        assert {e.value for e in events if e.kind == "duty" and e.pin == pin} <= {0, duty}


def test_bad_profile_stops_the_bridge_with_a_clear_error(tmp_path: Path,
                                                        procs: rosproc.ProcessGroup) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text((CONFIG / "hardware_itv2050.yaml").read_text().replace(
        "pins: [9, 10, 11]", "pins: [9, 10, 12]"))
    bridge = procs.executable("bridge", "-p", f"hardware_profile:={bad}")
    assert bridge.wait(30) == 2, bridge.output()
    assert f"hardware profile {bad}: regulator.pins = [9, 10, 12]; allowed: PWM pins" in \
        bridge.stderr()


def test_missing_port_keeps_running_and_reports(tmp_path: Path, procs: rosproc.ProcessGroup,
                                                probe: rosproc.Probe) -> None:
    diag = probe.record("/diagnostics", DiagnosticArray, COMMAND_QOS)
    missing = tmp_path / "no-such-tty"
    bridge = _bridge(procs, missing)
    probe.wait_for_messages(diag, 3)
    msg = diag.last()
    assert msg.status[0].level == DiagnosticStatus.ERROR
    assert msg.status[0].hardware_id == "snake_uno"
    assert _diag(diag)["link"] in ("down", "connecting")
    assert bridge.alive()
    assert f"cannot open {missing}" in bridge.stderr()


def test_wrongly_typed_parameter_is_a_clear_startup_error(procs: rosproc.ProcessGroup) -> None:
    bridge = procs.executable("bridge", "-p", "command_rate_hz:=50")
    assert bridge.wait(30) == 2, bridge.output()
    assert "command_rate_hz" in bridge.stderr()


def test_each_setpoint_reaches_its_own_regulator_and_is_reported(
        uno: fh.FirmwareHarness, procs: rosproc.ProcessGroup, probe: rosproc.Probe) -> None:
    """Three different setpoints through the bridge: each on its own pin (tail D9, middle D10,
    head D11), measured back on applied/pressures in the same order (the simulated regulators'
    monitor outputs), and in /diagnostics."""
    diag = probe.record("/diagnostics", DiagnosticArray, COMMAND_QOS)
    applied = probe.record("applied/pressures", Float64MultiArray, COMMAND_QOS)
    _bridge(procs, uno.link)
    cmd = Commander(probe)
    pattern = (1, 0, 0, 1, 0, 1)
    setpoints = [0.4e6, 0.5e6, 0.6e6]
    duties = tuple(_duty(p) for p in setpoints)
    assert len(set(duties)) == 3, duties  # a swap of any two channels would show
    cmd.set(valves_to_msg(pattern), pressures_to_msg(setpoints))
    uno.wait_until(_has(pattern, duties), 15.0, "each setpoint on its own pin")
    # What the regulators deliver, measured, channel by channel: the 8-bit duty's share of the
    # full scale, to two ADC counts (the ADC's step, and the lag's last approach)
    want = [d / 255 * PROFILE.full_scale_pa for d in duties]
    rosproc.wait_for(lambda: any(list(m.data) == pytest.approx(
                         want, abs=2 * PROFILE.monitor_resolution_pa)
                                 for m in applied.messages()), 10.0,
                     "applied/pressures measuring the three setpoints")
    rosproc.wait_for(lambda: _diag(diag).get("link") == "up"
                     and _diag(diag).get("firmware clamped") == "no", 10.0,
                     "/diagnostics with the link up and a firmware status")
    d = _diag(diag)
    assert d["setpoint MPa"] == " ".join(
        f"{PROFILE.from_signal(PROFILE.to_signal(p)) / 1e6:.3f}" for p in setpoints)
    assert d["firmware version"] == f"2.0.0 (protocol {P.PROTOCOL_VERSION})"
    assert d["firmware max signal"] == str(PROFILE.max_signal)
    assert 0.0 <= float(d["status age s"]) < 1.0, d["status age s"]
    assert diag.last().status[0].level == DiagnosticStatus.OK, diag.last().status[0].message


def test_a_firmware_that_clamps_below_the_profile_gets_only_the_safe_state(
        uno: fh.FirmwareHarness, procs: rosproc.ProcessGroup, probe: rosproc.Probe) -> None:
    """The ITV2050 build clamps at signal 47331; the ITV2010 profile may command up to 65535
    (0.1 MPa of 0.1): a mismatch. The bridge streams only the safe state, reports ERROR and
    logs it once."""
    diag = probe.record("/diagnostics", DiagnosticArray, COMMAND_QOS)
    itv2010 = hardware_profile.load(CONFIG / "hardware_itv2010.yaml")
    assert itv2010.max_signal > PROFILE.max_signal + 1
    bridge = _bridge(procs, uno.link, f"hardware_profile:={CONFIG / 'hardware_itv2010.yaml'}")
    cmd = Commander(probe)
    pattern = (1, 1, 0, 0, 1, 1)
    cmd.set(valves_to_msg(pattern), pressures_to_msg([0.05e6] * 3))

    def refused_for_a_while() -> bool:
        msgs = [m for m in diag.messages() if "mismatch" in m.status[0].message]
        return len(msgs) >= 5 and int(_values(msgs[-1]).get("commands accepted", "0")) >= 10

    rosproc.wait_for(refused_for_a_while, 20.0, "5 mismatch reports while commands arrive")
    last = diag.last().status[0]
    assert last.level == DiagnosticStatus.ERROR, last.message
    assert "firmware clamps at signal 47331" in last.message and "65535" in last.message
    assert _values(diag.last())["link"] == "up"
    events = uno.snapshot()
    assert {s for _, s in fh.valve_timeline(events, VALVES)} <= {SAFE}
    assert all(e.value == 0 for e in events if e.kind == "duty" and e.pin in REGS)
    assert bridge.stderr().count("firmware/profile mismatch") == 1, bridge.stderr()
