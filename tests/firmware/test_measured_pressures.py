"""Measured pressures end to end: gait -> DDS -> bridge -> pty -> the firmware in simavr ->
simulated ITV regulators (first-order lag) -> their 1-5 V monitor outputs -> the ADC -> STATUS
-> bridge -> `applied/pressures` and /diagnostics. Real nodes, real DDS, the real firmware.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from snake_control.hardware import profile as hardware_profile
from snake_control.hardware import protocol as P  # noqa: N812 - short name for a codec
from snake_control.hardware.pressure_monitor import GRACE_S, tolerance_pa
from snake_msgs_py.contract import (
    TOPIC_APPLIED_PRESSURES,
    TOPIC_DIAGNOSTICS,
    TOPIC_PRESSURE_SETPOINTS,
)
from snake_msgs_py.robot import REGULATOR_NAMES
from tests.support import firmware_harness as fh
from tests.support import rosproc

pytestmark = [pytest.mark.firmware, pytest.mark.ros]
fh.skip_without_toolchain()

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from snake_msgs_py.messages import COMMAND_QOS, DIAGNOSTICS_QOS  # noqa: E402

CONFIG = Path(__file__).resolve().parents[2] / "config"
PROFILE = hardware_profile.load(CONFIG / "hardware_itv2050.yaml")
#: One ADC count in pascals (about 1.1 kPa): the resolution of a measured pressure.
COUNT_PA = PROFILE.monitor_resolution_pa
#: Generous failure bounds (not measurements): a loaded machine starts nodes slowly.
TIMEOUT_S = 60.0
#: How much later than settling time + GRACE_S the loss's WARN may come (a failure bound).
WARN_SLACK_S = 1.0


@pytest.fixture(scope="module")
def built() -> tuple[Path, Path]:
    return fh.build()


def _uno(built: tuple[Path, Path], tmp_path: Path, **kw: Any) -> fh.FirmwareHarness:
    elf, harness = built
    return fh.FirmwareHarness(elf, harness, tmp_path / "ttyUNO", realtime=True,
                              tau_s=PROFILE.time_constant_s, **kw).start()


@pytest.fixture
def uno(built: tuple[Path, Path], tmp_path: Path) -> Iterator[fh.FirmwareHarness]:
    h = _uno(built, tmp_path)
    yield h
    h.stop()


def _bridge(procs: rosproc.ProcessGroup, link: Path) -> rosproc.NodeProcess:
    return procs.executable("bridge", "-p", f"port:={link}", "-p", "boot_wait_s:=0.0",
                            "-p", "diagnostics_period_s:=0.2",
                            "-p", f"hardware_profile:={CONFIG / 'hardware_itv2050.yaml'}")


def _delivered_pa(setpoint_pa: float) -> float:
    return fh.delivered_pa(PROFILE, setpoint_pa)


def _series(rec: rosproc.Recorder, i: int) -> list[float]:
    return [float(m.data[i]) for m in rec.messages()]


def _settled(rec: rosproc.Recorder, target_pa: float, n: int = 5) -> bool:
    """The last n readings of every regulator are within two counts of `target_pa`'s."""
    msgs = rec.messages()[-n:]
    want = fh.settled_reading_pa(PROFILE, target_pa)
    return len(msgs) == n and all(abs(float(v) - want) <= 2 * COUNT_PA
                                  for m in msgs for v in m.data)


def _rise(values: list[float], start: float, end: float) -> list[float]:
    """The readings strictly between 10 % and 90 % of the way from `start` to `end`."""
    lo, hi = sorted((start + 0.1 * (end - start), start + 0.9 * (end - start)))
    return [v for v in values if lo < v < hi]


def test_applied_pressures_follow_each_setpoint_with_the_regulator_lag(
        uno: fh.FirmwareHarness, procs: rosproc.ProcessGroup, probe: rosproc.Probe) -> None:
    measured = probe.record(TOPIC_APPLIED_PRESSURES, Float64MultiArray, COMMAND_QOS)
    setpoints = probe.record(TOPIC_PRESSURE_SETPOINTS, Float64MultiArray, COMMAND_QOS)
    _bridge(procs, uno.link)
    probe.wait_for_messages(measured, 1, TIMEOUT_S)
    assert _settled(measured, 0.0, 1), "vented regulators must read 0"
    gait = procs.executable("gait", "-p", "pressure:=0.55", "-p", "period:=1.0")
    probe.wait_for_messages(setpoints, 1, TIMEOUT_S)
    rosproc.wait_for(lambda: _settled(measured, 0.55e6), TIMEOUT_S, "readings at 0.55 MPa")
    up = len(measured)
    # a second setpoint, from the next period on
    probe.set_parameters("/gait", {"pressure": 0.40})
    rosproc.wait_for(lambda: _settled(measured, 0.40e6), TIMEOUT_S, "readings at 0.40 MPa")
    down = len(measured)
    assert gait.stop(60.0) == 0, gait.output()  # its safe state: every setpoint 0
    rosproc.wait_for(lambda: _settled(measured, 0.0), TIMEOUT_S, "readings back at 0")

    for i, name in enumerate(REGULATOR_NAMES):
        series = _series(measured, i)
        # each step passes through readings in between: the regulator's lag, not a jump; with a
        # 0.15 s time constant and a STATUS every 50 ms, 10 % -> 90 % takes about six statuses
        for (a, b), (start, end) in (((0, up), (0.0, 0.55e6)), ((up, down), (0.55e6, 0.40e6)),
                                     ((down, len(series)), (0.40e6, 0.0))):
            between = _rise(series[a:b], _delivered_pa(start), _delivered_pa(end))
            assert len(between) >= 2, f"{name}: {start:g} -> {end:g} Pa jumped: {series[a:b]}"
        # settled, each reading is the delivered pressure's ADC count, or one short of it on
        # the side it comes from (the lag's last count takes longest)
        for target, at, rising in ((0.55e6, up - 1, True), (0.40e6, down - 1, False),
                                   (0.0, len(series) - 1, False)):
            want = PROFILE.monitor_count(_delivered_pa(target))
            got = _count(series[at])
            allowed = (want - 1, want) if rising else (want, want + 1)
            assert allowed[0] <= got <= allowed[1] or (target == 0.0 and series[at] == 0.0), \
                f"{name} reads {series[at]:.0f} Pa (count {got}) for {_delivered_pa(target):.0f}" \
                f" Pa (count {want})"
        # and never a value off the ADC's grid
        for v in series:
            if v > 0:
                assert abs(_count(v) - _count_exact(v)) < 1e-6, f"{v} Pa is not an ADC count"


def _count_exact(pa: float) -> float:
    """The (fractional) ADC count a published pressure stands for."""
    volts = pa / PROFILE.full_scale_pa * (PROFILE.monitor_max_v - PROFILE.monitor_min_v) \
        + PROFILE.monitor_min_v
    return volts * (P.MONITOR_FULL_SCALE + 1) / PROFILE.adc_reference_v


def _count(pa: float) -> int:
    return round(_count_exact(pa))


def _warnings(rec: rosproc.Recorder) -> list[tuple[float, str]]:
    """(probe receive time, message) of every pressure WARN on /diagnostics (not, say, the
    watchdog's before the gait's first command)."""
    return [(s.t, s.msg.status[0].message) for s in rec.snapshot()
            if s.msg.status[0].level == DiagnosticStatus.WARN
            and "_regulator reads" in s.msg.status[0].message]


@pytest.mark.slow
def test_a_lost_supply_warns_naming_the_regulator(built: tuple[Path, Path], tmp_path: Path,
                                                  procs: rosproc.ProcessGroup,
                                                  probe: rosproc.Probe) -> None:
    loss_at = 20.0  # simulated s: after the gait has the regulators up, on a loaded machine too
    uno = _uno(built, tmp_path, supply_loss_at_s=loss_at, wall=True)
    try:
        measured = probe.record(TOPIC_APPLIED_PRESSURES, Float64MultiArray, COMMAND_QOS)
        diags = probe.record(TOPIC_DIAGNOSTICS, DiagnosticArray, DIAGNOSTICS_QOS)
        _bridge(procs, uno.link)
        procs.executable("gait", "-p", "pressure:=0.55", "-p", "period:=1.0")
        rosproc.wait_for(lambda: bool(_warnings(diags)), TIMEOUT_S + loss_at,
                         "a pressure WARN on /diagnostics")
        events = uno.snapshot()
    finally:
        uno.stop()
    t_warn, message = _warnings(diags)[0]
    for name in REGULATOR_NAMES:
        assert re.search(rf"{name} reads 0\.0\d\d MPa, setpoint 0\.550 MPa", message), message
    assert "supply lost" in message
    # before the loss every reading had reached the setpoint (so the WARN is the loss's)
    before = [s for s in measured.snapshot() if s.t < t_warn]
    settled = fh.settled_reading_pa(PROFILE, 0.55e6)
    assert any(all(abs(v - settled) <= 2 * COUNT_PA for v in s.msg.data)
               for s in before), "the regulators never reached 0.55 MPa before the WARN"
    # not before settling time + 1 s after the loss, on the wall clock of both processes
    loss_ns = int(loss_at * 1e9)
    t_ns, wall_ns = next((e.t_ns, e.value) for e in events
                         if e.kind == "wall" and e.t_ns >= loss_ns)
    loss_wall_s = (wall_ns - (t_ns - loss_ns)) / 1e9  # simavr runs throttled to real time
    assert t_warn - loss_wall_s >= PROFILE.settling_time_s + GRACE_S, (t_warn, loss_wall_s)
    # ...and not much after it either: from the bridge's first report that shows the readings
    # off to its WARN, on the bridge's own stamps (a slow test process does not count), the
    # settling time + 1 s and at most one more second (the 50 ms STATUS and a loaded bridge)
    def stamp_s(msg: Any) -> float:
        return float(msg.header.stamp.sec) + 1e-9 * float(msg.header.stamp.nanosec)

    def on_target(msg: Any) -> list[bool]:
        values = {kv.key: kv.value for kv in msg.status[0].values}
        readings = [float(v) for v in values.get("measured MPa", "").split()]
        return [abs(r - 0.55) <= tolerance_pa(0.55e6) / 1e6 for r in readings]

    reports = [s.msg for s in diags.snapshot()]
    up = next(k for k, m in enumerate(reports) if on_target(m) == [True] * 3)
    first_off = next(m for m in reports[up:] if on_target(m) == [False] * 3)
    warn = next(m for m in reports if m.status[0].level == DiagnosticStatus.WARN
                and "_regulator reads" in m.status[0].message)
    late_s = stamp_s(warn) - stamp_s(first_off)
    assert late_s <= PROFILE.settling_time_s + GRACE_S + WARN_SLACK_S, \
        f"the WARN came {late_s:.2f} s after the first report of the loss"
    values = {kv.key: kv.value for kv in diags.snapshot()[-1].msg.status[0].values}
    assert values["setpoint MPa"] == "0.550 0.550 0.550"
    assert values["pressure check"] != "ok"
