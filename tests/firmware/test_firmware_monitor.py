"""The regulators' monitor readings in STATUS, and the firmware mends of protocol 2 (no ROS).

The compiled firmware runs in simavr with three simulated ITV regulators (fil_harness.c): PWM
duty -> RC + LM358 chain -> delivered pressure with the profile's first-order lag -> 1-5 V
monitor output on A0-A2. The harness reports the delivered pressures with simulated timestamps;
each STATUS's readings are checked against them at the STATUS's own `uptime_ms`.
"""

from __future__ import annotations

import math
import struct
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from snake_control.hardware import profile as hardware_profile
from snake_control.hardware import protocol as P  # noqa: N812 - short name for a codec used everywhere
from tests.support import firmware_harness as fh

pytestmark = pytest.mark.firmware
fh.skip_without_toolchain()

PROFILE = hardware_profile.load()
REG_PINS = PROFILE.regulator_pins
V = P.PROTOCOL_VERSION
#: How far a STATUS's uptime_ms may be from the simulated instant its readings were converted:
#: millis() truncates (up to 1 ms), a conversion is at most ~0.4 ms old, and the harness reports
#: the delivered pressure at most once per simulated millisecond.
WINDOW_NS = 2_500_000


@pytest.fixture(scope="module")
def built() -> tuple[Path, Path]:
    return fh.build()


def _harness(built: tuple[Path, Path], tmp_path: Path, realtime: bool = True,
             supply_loss_at_s: float | None = None, host_paced: bool = True
             ) -> fh.FirmwareHarness:
    """Host-paced unless the watchdog is the subject: these tests' host is a thread of the
    test process, and a stall of it would let the 250 ms watchdog vent mid-measurement."""
    elf, harness = built
    return fh.FirmwareHarness(elf, harness, tmp_path / "uno", realtime=realtime,
                              host_paced=host_paced,
                              tau_s=PROFILE.time_constant_s, full_scale_pa=PROFILE.full_scale_pa,
                              monitor_v=(PROFILE.monitor_min_v, PROFILE.monitor_max_v),
                              supply_loss_at_s=supply_loss_at_s)


class Streamer:
    """Sends the current command every 20 ms, as the bridge does (the firmware's heartbeat)."""

    def __init__(self, client: fh.RawClient, valves: tuple[int, ...],
                 signals: tuple[int, ...]) -> None:
        self.client, self.valves, self.signals = client, valves, signals
        self.seq = 0
        self.first_seq = 1
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.seq = (self.seq + 1) & 0xFF or 1
            self.client.write(P.encode(P.CommandFrame(self.seq, self.valves, self.signals)))
            self._stop.wait(0.02)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2)


@pytest.fixture
def streamed(built: tuple[Path, Path],
             tmp_path: Path) -> Iterator[tuple[fh.FirmwareHarness, fh.RawClient]]:
    with _harness(built, tmp_path) as sim:
        client = fh.RawClient(sim.link)
        try:
            client.handshake()
            yield sim, client
        finally:
            client.close()


def _statuses(client: fh.RawClient) -> list[P.StatusFrame]:
    return [f for f in list(client.frames) if isinstance(f, P.StatusFrame)]


def _wait_uptime(client: fh.RawClient, uptime_ms: int, timeout: float = 20.0) -> P.StatusFrame:
    frame = client.wait_frame(P.StatusFrame, lambda f: f.uptime_ms >= uptime_ms,
                              timeout, f"a status at uptime {uptime_ms} ms")
    return frame


def _wait_ack(client: fh.RawClient, seq: int) -> P.StatusFrame:
    frame = client.wait_frame(P.StatusFrame, lambda f: f.ack_seq == seq,
                              10.0, f"a status acknowledging command {seq}")
    return frame


def _check_readings_follow_the_harness(events: list[fh.Event],
                                       statuses: list[P.StatusFrame]) -> None:
    """Every reading is the ADC count of the delivered pressure at the status's time, to one
    count (the harness feeds simavr's ADC so that it converts as the chip does, V x 1024 / V_ref,
    and the profile's monitor_count models that)."""
    for s in statuses:
        t = s.uptime_ms * 1_000_000
        for i in range(3):
            lo, hi = fh.pressure_range(events, i, t - WINDOW_NS, t + WINDOW_NS)
            low, high = PROFILE.monitor_count(lo) - 1, PROFILE.monitor_count(hi) + 1
            assert low <= s.monitor_counts[i] <= high, (
                f"regulator {i} at {s.uptime_ms} ms reads {s.monitor_counts[i]}; delivered "
                f"{lo}..{hi} Pa is {low + 1}..{high - 1} counts")


def _delivered_pa(signal: int) -> float:
    """What the simulated regulator settles at for `signal`: the 8-bit duty's share of 10 V."""
    return P.duty_of_signal(signal) / 255 * PROFILE.full_scale_pa


def test_status_readings_follow_the_regulator_with_its_lag(
        streamed: tuple[fh.FirmwareHarness, fh.RawClient]) -> None:
    sim, client = streamed
    idle = _wait_uptime(client, 0)
    # Before any command every regulator is vented: 1 V, count 204 (0 Pa within one count).
    assert all(abs(PROFILE.monitor_pa(c)) <= PROFILE.monitor_resolution_pa
               for c in idle.monitor_counts), idle
    setpoints = (600e3, 300e3, 0.0)
    signals = tuple(PROFILE.to_signal(p) for p in setpoints)
    streamer = Streamer(client, (1, 0, 1, 0, 0, 0), signals)
    try:
        first = client.wait_frame(P.StatusFrame, lambda f: not f.flags
                                  and f.signals == signals, 10.0, "the first status applying it")
        last = _wait_uptime(client, first.uptime_ms + 1500)
    finally:
        streamer.stop()
    events = sim.snapshot()
    t_cmd = next(e.t_ns for e in events if e.kind == "duty" and e.pin == REG_PINS[0]
                 and e.value == P.duty_of_signal(signals[0]))
    applied = [s for s in _statuses(client) if first.uptime_ms <= s.uptime_ms <= last.uptime_ms]
    assert len(applied) >= 25, "a status every 50 ms"
    _check_readings_follow_the_harness(events, applied)

    # Not instantly: the first status after the command still reads well below the setpoint...
    assert PROFILE.monitor_pa(first.monitor_counts[0]) < 0.5 * setpoints[0], first
    # ...the delivered pressure lags by the profile's time constant (plus the RC filter's few
    # tens of ms): it crosses 1 - 1/e of its final value between tau and tau + 60 ms...
    final = _delivered_pa(signals[0])
    t63 = next(e.t_ns for e in events if e.kind == "pressure" and e.pin == 0
               and e.value >= final * (1 - math.exp(-1)))
    lag_s = (t63 - t_cmd) / 1e9
    assert PROFILE.time_constant_s <= lag_s <= PROFILE.time_constant_s + 0.06, lag_s
    # ...and after 1.5 s every reading is its settled value within one ADC count.
    for i, sig in enumerate(signals):
        assert abs(last.monitor_counts[i] - PROFILE.monitor_count(_delivered_pa(sig))) <= 1, last
        assert abs(PROFILE.monitor_pa(last.monitor_counts[i]) - _delivered_pa(sig)) <= (
            2 * PROFILE.monitor_resolution_pa), last


def test_a_lost_supply_drops_the_readings_whatever_is_commanded(built: tuple[Path, Path],
                                                                tmp_path: Path) -> None:
    loss_s = 1.0
    with _harness(built, tmp_path, supply_loss_at_s=loss_s) as sim:
        client = fh.RawClient(sim.link)
        try:
            client.handshake()
            signals = (PROFILE.to_signal(500e3),) * 3
            streamer = Streamer(client, (1,) * 6, signals)
            try:
                end = _wait_uptime(client, int(loss_s * 1000 + 8 * PROFILE.time_constant_s * 1000))
            finally:
                streamer.stop()
        finally:
            client.close()
        events = sim.snapshot()
    statuses = [s for s in _statuses(client)
                if s.signals == signals and s.uptime_ms <= end.uptime_ms]
    _check_readings_follow_the_harness(events, statuses)
    before = [s for s in statuses if s.uptime_ms < loss_s * 1000]
    assert before and all(abs(PROFILE.monitor_pa(c) - _delivered_pa(signals[0])) < 0.1 * 500e3
                          for c in before[-1].monitor_counts), before[-1]
    # The firmware still commands 0.5 MPa (the STATUS says so) while the readings fall to 0.
    assert end.signals == signals and not end.flags
    assert all(abs(PROFILE.monitor_pa(c)) <= PROFILE.monitor_resolution_pa
               for c in end.monitor_counts), end
    just_after = next(s for s in statuses if s.uptime_ms >= loss_s * 1000 + 30)
    assert all(PROFILE.monitor_pa(c) > 0.5 * 500e3 for c in just_after.monitor_counts), (
        "the pressure falls with the regulator's lag, not at once")


def test_clamped_survives_the_command_watchdog(built: tuple[Path, Path], tmp_path: Path) -> None:
    """CLAMPED means 'the last COMMAND exceeded max_signal' (PROTOCOL.md): a watchdog trip
    does not change which command was last; the next unclamped COMMAND clears it."""
    with _harness(built, tmp_path, realtime=False, host_paced=False) as sim:
        client = fh.RawClient(sim.link)
        try:
            client.handshake()
            client.write(P.encode(P.CommandFrame(5, (1, 0, 0, 0, 0, 0), (65535, 0, 0))))
            tripped = client.wait_frame(P.StatusFrame, lambda f: f.ack_seq == 5
                                        and f.watchdog_tripped, 10.0, "the watchdog's status")
            assert tripped.flags == P.FLAG_WATCHDOG | P.FLAG_CLAMPED, tripped
            assert tripped.signals == (0, 0, 0) and tripped.valves == (0,) * 6
            client.write(P.encode(P.CommandFrame(6, (1, 0, 0, 0, 0, 0), (1000, 0, 0))))
            ok = client.wait_frame(P.StatusFrame, lambda f: f.ack_seq == 6,
                                   10.0, "the next command's status")
            assert ok.flags == 0, ok
        finally:
            client.close()
        assert sim.stop() == 0


def test_pwm_shows_only_commanded_duties(built: tuple[Path, Path], tmp_path: Path) -> None:
    """Leaving 0 (or 255) a channel goes straight to the new duty: no stale compare value,
    not even for a few instructions (the harness reads the duty after every timer write)."""
    duties = [112, 0, 16, 0, 255, 40, 255, 0, 200]
    # Real time and host-paced: the commands come one by one, and the 250 ms command watchdog
    # never vents between them however long the test process takes to send the next.
    with _harness(built, tmp_path) as sim:
        client = fh.RawClient(sim.link)
        try:
            client.handshake()
            for seq, d in enumerate(duties, start=1):
                signal = (d * 65535 + 127) // 255
                assert P.duty_of_signal(signal) == d
                signals = (signal, signal, 65535 - signal)
                client.write(P.encode(P.CommandFrame(seq, (0,) * 6, signals)))
                _wait_ack(client, seq)
        finally:
            client.close()
        events = sim.snapshot()
    for pin, expected in ((REG_PINS[0], duties), (REG_PINS[1], duties),
                          (REG_PINS[2], [255 - d for d in duties])):
        expected = [min(d, P.duty_of_signal(PROFILE.max_signal)) for d in expected]  # the clamp
        shown = [e.value for e in events if e.kind == "duty" and e.pin == pin]
        dedup = [d for k, d in enumerate(expected) if k == 0 or d != expected[k - 1]]
        assert shown[0] == 0 and shown[1:] == dedup, (pin, shown)


def _command_bytes(seq: int) -> bytes:
    frame = P.encode(P.CommandFrame(seq, (seq & 1, 0, 0, 0, 0, 1), (0, 0, 0)))
    assert len(frame) == 14
    return frame


@pytest.mark.parametrize(("extra", "overruns"), [(0, 0), (1, 1)])
def test_receive_ring_holds_exactly_128_bytes(tmp_path: Path, extra: int, overruns: int) -> None:
    """During a 30 ms stall (test hook 0x7D) exactly 128 bytes arrive: all are kept (two empty
    blocks and nine 14-byte commands). One byte more (a third empty block) is lost, and the next
    frame is dropped as one overrun with the ninth command it merges with."""
    elf, harness = fh.build(test_hooks=True)
    with fh.FirmwareHarness(elf, harness, tmp_path / "uno", realtime=True) as sim:
        client = fh.RawClient(sim.link)
        try:
            hellos = client.handshake_counting_hellos()
            stall = P.cobs_encode(struct.pack("<BBB", V, 0x7D, 1) + struct.pack(
                ">H", P.crc16(struct.pack("<BBB", V, 0x7D, 1)))) + b"\x00"
            fill = b"\x00" * (2 + extra) + b"".join(_command_bytes(10 + k) for k in range(9))
            assert len(fill) == 128 + extra
            client.write(stall + fill)
            eight = client.wait_frame(P.StatusFrame, lambda f: f.good_frames >= hellos + 8,
                                      10.0, "8 commands")
            settled = _wait_uptime(client, eight.uptime_ms + 1)  # the ring is read out
            total = settled.good_frames + settled.overruns
            client.write(_command_bytes(30))
            client.wait_frame(P.StatusFrame, lambda f: f.good_frames + f.overruns > total,
                              10.0, "the next frame")
            client.write(_command_bytes(31))
            end = client.wait_frame(P.StatusFrame, lambda f: f.ack_seq == 31,
                                    10.0, "the last frame")
        finally:
            client.close()
    assert end.overruns == overruns, end
    assert (end.crc_errors, end.framing_errors, end.rejected) == (0, 0, 0), end
    expected_good = 9 + 2 if extra == 0 else 8 + 1
    assert end.good_frames - hellos == expected_good, end


@pytest.mark.parametrize("host_paced", [True, False])
def test_a_host_paced_harness_holds_simulated_time_while_the_host_is_silent(
        built: tuple[Path, Path], tmp_path: Path, host_paced: bool) -> None:
    """What the host-paced tests above stand on (fil_harness.c --host-paced): 200 ms of
    simulated time after the host's last frame the harness holds, and however long the host
    then stays silent, its next frame comes inside the 250 ms watchdog. Without the option
    nothing holds: simulated time runs on through the silence until the watchdog vents."""
    pattern = (1, 0, 0, 1, 1, 0)
    with _harness(built, tmp_path, host_paced=host_paced) as sim:
        client = fh.RawClient(sim.link)
        try:
            client.handshake()
            client.write(P.encode(P.CommandFrame(1, pattern, (0, 0, 0))))
            _wait_ack(client, 1)
            t_first = max(e.t_ns for e in sim.snapshot() if e.kind == "delim")
            if host_paced:
                sim.wait_until(lambda ev: any(e.kind == "hold" and e.t_ns > t_first for e in ev),
                               10.0, "the hold")
                time.sleep(0.5)  # the stimulus: the host stays silent after the hold
            else:
                client.wait_frame(P.StatusFrame, lambda f: f.ack_seq == 1
                                  and f.watchdog_tripped, 10.0, "the watchdog's vent")
            client.write(P.encode(P.CommandFrame(2, pattern, (0, 0, 0))))
            _wait_ack(client, 2)
        finally:
            client.close()
        events = sim.snapshot()
    second = next(e.t_ns for e in events if e.kind == "delim" and e.t_ns > t_first)
    holds = [e.t_ns for e in events if e.kind == "hold" and t_first < e.t_ns < second]
    line = fh.valve_timeline(events, PROFILE.valve_pins)
    start = next(k for k, (_, state) in enumerate(line) if state == pattern)
    vented = any(state == (0,) * 6 for _, state in line[start:])
    # (Until its first command the firmware reports the watchdog tripped: the boot state.)
    tripped = any(s.ack_seq == 1 and s.watchdog_tripped for s in _statuses(client))
    if host_paced:
        assert len(holds) == 1 and 195e6 <= holds[0] - t_first <= 205e6, (holds, t_first)
        assert 195e6 <= second - t_first < 250e6, second - t_first
        assert not tripped and not vented, line
    else:
        assert not any(e.kind == "hold" for e in events)
        assert vented, line  # the pins agree with the status


@pytest.mark.parametrize(("args", "message"), [
    (["--tau", "0"], "--tau 0: allowed a number from 0.0001 to 100"),
    (["--supply-loss-at", "-2"], "--supply-loss-at -2: allowed a number from 0 to 1e+09"),
    (["--monitor-v", "5,1"], "--monitor-v 5,1: allowed 0 <= LO < HI <= 5"),
    (["--full-scale-pa", "lots"], "--full-scale-pa lots: allowed a number"),
])
def test_harness_refuses_bad_regulator_options(built: tuple[Path, Path], args: list[str],
                                               message: str) -> None:
    elf, harness = built
    out = subprocess.run([str(harness), str(elf), *args], capture_output=True, text=True,
                         timeout=30)
    assert out.returncode == 2 and out.stdout == "", out
    assert out.stderr.startswith(f"fil_harness: {message}"), out.stderr
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr
