"""The compiled firmware in simavr, driven byte by byte over its pseudo-terminal (no ROS).

Corruption, the firmware's clamp and its command watchdog, asserted on the harness's pin and
duty reports with simulated timestamps.
"""

from __future__ import annotations

import random
import struct
from collections.abc import Iterator
from pathlib import Path

import pytest

from snake_control.hardware import profile as hardware_profile
from snake_control.hardware import protocol as P  # noqa: N812 - short name for a codec used everywhere
from tests.support import firmware_harness as fh

pytestmark = pytest.mark.firmware
fh.skip_without_toolchain()

PROFILE = hardware_profile.load()
VALVE_PINS = PROFILE.valve_pins
REG_PINS = PROFILE.regulator_pins
V = P.PROTOCOL_VERSION


@pytest.fixture(scope="module")
def built() -> tuple[Path, Path]:
    return fh.build()


def _start(built: tuple[Path, Path], tmp_path: Path, realtime: bool) -> fh.FirmwareHarness:
    elf, harness = built
    return fh.FirmwareHarness(elf, harness, tmp_path / "uno", realtime=realtime).start()


@pytest.fixture
def sim(built: tuple[Path, Path], tmp_path: Path) -> Iterator[fh.FirmwareHarness]:
    h = _start(built, tmp_path, realtime=False)
    yield h
    assert h.stop() == 0


@pytest.fixture
def client(sim: fh.FirmwareHarness) -> Iterator[fh.RawClient]:
    c = fh.RawClient(sim.link)
    c.handshake()
    yield c
    c.close()


def _bits(pattern: int) -> tuple[int, ...]:
    return tuple((pattern >> k) & 1 for k in range(6))


def _status_after(client: fh.RawClient, seq: int, good: int) -> P.StatusFrame:
    """The first status that acknowledges `seq` and has counted `good` good frames."""
    frame = client.wait_frame(
        P.StatusFrame, lambda f: f.ack_seq == seq and f.good_frames >= good,
        10.0, f"a status acknowledging seq {seq} after {good} good frames")
    return frame


def _raw(version: int, ftype: int, seq: int, body: bytes, crc_xor: int = 0) -> bytes:
    raw = struct.pack("<BBB", version, ftype, seq) + body
    return P.cobs_encode(raw + struct.pack(">H", P.crc16(raw) ^ crc_xor)) + b"\x00"


def _damaged(rng: random.Random, seq: int) -> bytes:
    """One damaged frame, ending in a delimiter, built from a command no good frame sends:
    odd valve parity and signals 2048 off the good grid."""
    odd = rng.choice([p for p in range(64) if bin(p).count("1") % 2 == 1])
    sig = [2048 + 4096 * rng.randrange(16) for _ in range(3)]
    body = struct.pack("<B3H", odd, *sig)
    good_wire = _raw(V, P.TYPE_COMMAND, seq, body)
    kind = rng.randrange(6)
    if kind == 0:  # 1 to 3 bit flips anywhere but the delimiter
        wire = bytearray(good_wire[:-1])
        for bit in rng.sample(range(8 * len(wire)), rng.randint(1, 3)):
            wire[bit // 8] ^= 1 << (bit % 8)
        return bytes(wire) + b"\x00"
    if kind == 1:  # truncated
        return good_wire[:rng.randrange(1, len(good_wire) - 1)] + b"\x00"
    if kind == 2:  # garbage
        return bytes(rng.randrange(1, 256) for _ in range(rng.randint(1, 70))) + b"\x00"
    if kind == 3:  # wrong CRC
        return _raw(V, P.TYPE_COMMAND, seq, body, crc_xor=rng.randrange(1, 65536))
    if kind == 4:  # good CRC, bad length or unknown type or version
        return rng.choice([_raw(V, P.TYPE_COMMAND, seq, body[:rng.randrange(7)]),
                           _raw(V, P.TYPE_COMMAND, seq, body + b"\x01"),
                           _raw(V, 0x55, seq, body),
                           _raw(V + 1, P.TYPE_COMMAND, seq, body)])
    # valve bits 6-7 set, otherwise a valid command
    return _raw(V, P.TYPE_COMMAND, seq, struct.pack("<B3H", odd | 0x80, *sig))


@pytest.mark.slow
def test_corruption_never_moves_a_pin_and_is_counted(sim: fh.FirmwareHarness,
                                                     client: fh.RawClient) -> None:
    rng = random.Random(4)
    good_patterns = [p for p in range(64) if bin(p).count("1") % 2 == 0]
    commanded_valves: set[tuple[int, ...]] = {(0,) * 6}
    commanded_duties = {pin: {0} for pin in REG_PINS}
    n_good, n_damaged, seq = 0, 0, 0
    chunk = bytearray()
    while n_damaged < 10_000:
        seq = (seq + 1) & 0xFF
        valves = _bits(rng.choice(good_patterns))
        signals = tuple(4096 * rng.randrange(12) for _ in range(3))  # all below the clamp
        chunk += P.encode(P.CommandFrame(seq, valves, signals))
        n_good += 1
        commanded_valves.add(valves)
        for pin, s in zip(REG_PINS, signals, strict=True):
            commanded_duties[pin].add(P.duty_of_signal(s))
        for _ in range(5):
            chunk += _damaged(rng, seq)
            n_damaged += 1
        if len(chunk) > 512:
            client.write(bytes(chunk))
            chunk.clear()
    # A last good frame, so the status we wait for comes after every damaged one was counted.
    seq = (seq + 1) & 0xFF
    chunk += P.encode(P.CommandFrame(seq, valves, signals))
    n_good += 1
    client.write(bytes(chunk))
    hellos = 1 if client.sent.count(P.encode(P.HelloFrame(0))) == 1 else None
    assert hellos is not None, "the handshake took more than one HELLO; count them"
    status = _status_after(client, seq, n_good + hellos)

    # The firmware's counters agree, kind by kind, with the host decoder run on the same bytes.
    ref = P.StreamDecoder()
    list(ref.feed(bytes(client.sent)))
    assert status.good_frames == n_good + hellos == ref.counters.good_frames
    assert status.overruns == 0
    assert (status.crc_errors, status.framing_errors, status.rejected) == (
        ref.counters.crc_errors, ref.counters.framing_errors, ref.counters.rejected)
    assert status.crc_errors + status.framing_errors + status.rejected >= n_damaged

    events = sim.snapshot()
    seen = {state for _, state in fh.valve_timeline(events, VALVE_PINS)}
    assert len(seen) > 10, "the valves barely moved: the test would prove nothing"
    assert seen <= commanded_valves, f"states no valid frame commanded: {seen - commanded_valves}"
    for pin in REG_PINS:
        duties = {e.value for e in events if e.kind == "duty" and e.pin == pin}
        assert duties <= commanded_duties[pin], (pin, duties - commanded_duties[pin])
    assert status.valves == valves


def test_setpoints_above_the_compile_time_maximum_are_clamped(sim: fh.FirmwareHarness,
                                                              client: fh.RawClient) -> None:
    ready = next(f for f in client.frames if isinstance(f, P.ReadyFrame))
    # Rounded as the host rounds: the profile's own maximum is exactly the clamp.
    assert ready.max_signal == PROFILE.max_signal == PROFILE.to_signal(650e3) == 47331
    top = PROFILE.max_signal
    client.write(P.encode(P.CommandFrame(8, (1, 0, 0, 0, 0, 0), (top, top, top))))
    status = _status_after(client, 8, 2)
    assert status.signals == (top, top, top)
    assert not status.flags & P.FLAG_CLAMPED, "a command at the profile's limit is not clamped"
    client.write(P.encode(P.CommandFrame(9, (1, 1, 0, 0, 0, 0), (65535, 1000, top + 1))))
    status = _status_after(client, 9, 3)
    assert status.signals == (ready.max_signal, 1000, ready.max_signal)
    assert status.flags & P.FLAG_CLAMPED
    def duties(ev: list[fh.Event], pin: int) -> list[int]:
        return [e.value for e in ev if e.kind == "duty" and e.pin == pin]

    events = sim.wait_until(lambda ev: 184 in duties(ev, REG_PINS[0]), 5.0, "the clamped duty")
    assert max(max(duties(events, pin)) for pin in REG_PINS) == 184  # never above the clamp
    assert P.duty_of_signal(1000) in duties(events, REG_PINS[1])


def test_watchdog_vents_within_250_ms_of_the_last_frame(sim: fh.FirmwareHarness,
                                                        client: fh.RawClient) -> None:
    pattern = (1, 0, 1, 1, 0, 1)
    for seq in range(1, 6):
        client.write(P.encode(P.CommandFrame(seq, pattern, (20000, 30000, 40000))))
    sim.wait_until(lambda ev: fh.valves_now(ev, VALVE_PINS) == pattern, 5.0, "the pattern")
    # The last frame alone: the harness stamps a delimiter when it enters simavr's UART queue,
    # so a queue full of earlier bytes would shift it by up to 64 byte times.
    client.write(P.encode(P.CommandFrame(6, pattern, (20000, 30000, 40000))))
    events = sim.wait_until(lambda ev: fh.valves_now(ev, VALVE_PINS) == (0,) * 6
                            and all(fh.duty_now(ev, p) == 0 for p in REG_PINS),
                            10.0, "the watchdog's safe state")
    t_safe = fh.valve_timeline(events, VALVE_PINS)[-1][0]
    t_last = max(e.t_ns for e in events if e.kind == "delim" and e.t_ns < t_safe)
    assert 200e6 <= t_safe - t_last <= 250e6, f"vented {(t_safe - t_last) / 1e6:.2f} ms after"
    status = client.wait_frame(P.StatusFrame, lambda f: f.watchdog_tripped
                               and f.ack_seq == 6, 5.0, "a WATCHDOG status")
    assert status.valves == (0,) * 6
    # ...until the next valid command.
    client.write(P.encode(P.CommandFrame(7, pattern, (0, 0, 0))))
    sim.wait_until(lambda ev: fh.valves_now(ev, VALVE_PINS) == pattern, 5.0, "recovery")


def test_hardware_watchdog_resets_a_hung_loop(tmp_path: Path) -> None:
    """A test build hangs its loop on frame type 0x7E; the AVR watchdog must reset the chip,
    which drops every output (pins become inputs) and announces READY again."""
    elf, harness = fh.build(test_hooks=True)
    # Real time and host-paced: a host slowed by a loaded machine would otherwise let the
    # command watchdog (not the hardware one) vent first. The times asserted are simulated.
    with fh.FirmwareHarness(elf, harness, tmp_path / "uno", realtime=True,
                            host_paced=True) as sim:
        client = fh.RawClient(sim.link)
        try:
            first = client.handshake()
            # simavr sets MCUSR as the chip does: PORF (0x01) at power-on, WDRF (0x08) below.
            assert first.reset_cause == 0x01, first
            pattern = (1, 1, 0, 1, 0, 1)
            client.write(P.encode(P.CommandFrame(1, pattern, (30000, 30000, 30000))))
            sim.wait_until(lambda ev: fh.valves_now(ev, VALVE_PINS) == pattern, 5.0, "pattern")
            readies = sum(isinstance(f, P.ReadyFrame) for f in client.frames)
            client.write(_raw(V, 0x7E, 2, b""))
            events = sim.wait_until(lambda ev: fh.valves_now(ev, VALVE_PINS) == (0,) * 6
                                    and all(fh.duty_now(ev, p) == 0 for p in REG_PINS),
                                    5.0, "the reset's safe outputs")
            t_safe = fh.valve_timeline(events, VALVE_PINS)[-1][0]
            t_hang = max(e.t_ns for e in events if e.kind == "delim" and e.t_ns < t_safe)
            # WDTO_120MS nominal; the AVR's watchdog oscillator allows about +-10 %.
            assert 100e6 <= t_safe - t_hang <= 150e6, (t_safe - t_hang) / 1e6
            # the harness prints the reset after the pins it dropped: wait for its line too
            events = sim.wait_until(lambda ev: any(e.kind == "reset" and e.t_ns > t_hang
                                                   for e in ev), 5.0, "the reset's report")
            assert any(e.kind == "reset" and t_hang < e.t_ns <= t_safe + 1e6 for e in events)
            client.wait_frame(
                P.ReadyFrame,
                lambda f: sum(isinstance(g, P.ReadyFrame) for g in client.frames) > readies,
                5.0, "READY after the watchdog reset")
            ready = [f for f in client.frames if isinstance(f, P.ReadyFrame)][readies]
            assert ready.reset_cause & 0x08, f"reset cause 0x{ready.reset_cause:02x}: no WDRF"
        finally:
            client.close()


def test_a_hello_flood_gets_few_readies(sim: fh.FirmwareHarness, client: fh.RawClient) -> None:
    """READY answers HELLO at most once per 20 ms of firmware time: 50 HELLOs (about 30 ms on
    the wire) get at most 3 or 4 READYs, and every HELLO is still counted as a good frame."""
    readies = sum(isinstance(f, P.ReadyFrame) for f in client.frames)
    flood = b"".join(P.encode(P.HelloFrame(i)) for i in range(50))
    client.write(flood)
    client.write(P.encode(P.CommandFrame(42, (0, 0, 0, 0, 0, 1), (0, 0, 0))))
    status = _status_after(client, 42, 52)  # 1 handshake HELLO + 50 + the command
    assert status.good_frames == 52
    # Every READY is out before the next status's timestamp; wait for one more status.
    client.wait_frame(P.StatusFrame, lambda f: f.uptime_ms
                      >= status.uptime_ms + 60, 10.0, "a later status")
    replies = sum(isinstance(f, P.ReadyFrame) for f in client.frames) - readies
    assert 1 <= replies <= 5, replies


def test_bytes_lost_in_an_overrun_drop_exactly_the_damaged_frame(tmp_path: Path) -> None:
    """A test build busies its loop for 30 ms on frame type 0x7D while the host keeps sending:
    the 128-byte receive ring overflows. The frame that lost bytes is dropped and counted once,
    as an overrun; no other frame is damaged or counted as a CRC or framing error. The frames
    lost are counted exactly: the firmware's good-frame counter (the stall frame is not a good
    frame: test hooks are not counted) and the patterns that reached the pins agree."""
    elf, harness = fh.build(test_hooks=True)
    # Real time: the 30 ms stall lasts 30 ms of wall time too, so the burst, written at once, is
    # surely in simavr's UART queue by then, whatever else runs on this machine.
    with fh.FirmwareHarness(elf, harness, tmp_path / "uno", realtime=True) as sim:
        client = fh.RawClient(sim.link)
        try:
            hellos = client.handshake_counting_hellos()
            good = list(range(1, 64))
            burst = bytearray(_raw(V, 0x7D, 1, b""))
            sent = []
            for i in range(60):  # 840 bytes, about 73 ms on the wire
                seq = 2 + i
                pattern = _bits(good[i % len(good)])
                burst += P.encode(P.CommandFrame(seq, pattern, (0, 0, 0)))
                sent.append(seq)
            client.write(bytes(burst))
            last = sent[-1]
            status = client.wait_frame(
                P.StatusFrame, lambda f: f.ack_seq == last, 10.0,
                "a status acknowledging the last frame of the burst")
            lost = 60 - (status.good_frames - hellos)
            assert status.overruns == 1, status
            assert (status.crc_errors, status.framing_errors, status.rejected) == (0, 0, 0), status
            # The burst's last frame, after the loss, reached the pins (the firmware's 250 ms
            # watchdog vents them later, as nothing follows the burst: a loaded host may see
            # only that, so the timeline is checked, not the pins now).
            events = sim.wait_until(
                lambda ev: any(state == _bits(good[59])
                               for _, state in fh.valve_timeline(ev, VALVE_PINS)), 5.0,
                "the burst's last pattern on the pins")
            # Each burst frame has its own pattern, different from the one before: the frames
            # applied are the patterns the pins showed.
            shown = {state for _, state in fh.valve_timeline(events, VALVE_PINS)}
            applied = [i for i in range(60) if _bits(good[i]) in shown]
            missing = [i for i in range(60) if i not in applied]
            assert len(missing) == lost, (missing, lost)
            # 30 ms of stall is about 345 bytes on the wire; the ring keeps the first 128 (nine
            # 14-byte frames whole), the rest up to the stall's end is lost: one run of frames.
            assert missing == list(range(9, 9 + lost)), missing
            assert lost >= 2, f"{lost} frames lost: the ring did not overflow"
        finally:
            client.close()
