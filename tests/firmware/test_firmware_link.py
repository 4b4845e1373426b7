"""snake_control.hardware.serial_link against the firmware in simavr, without ROS: a missing port,
READY, streaming, losing the port, reconnecting, command expiry and the safe close."""

from __future__ import annotations

import os
import pty
import select
import threading
import tty
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import serial

from snake_control.hardware import profile as hardware_profile
from snake_control.hardware import protocol as P  # noqa: N812 - short name for a codec used everywhere
from snake_control.hardware.protocol import StatusFrame
from snake_control.hardware.serial_link import LinkConfig, LinkEvent, LinkState, SerialLink
from tests.support import firmware_harness as fh
from tests.support.rosproc import wait_for

pytestmark = pytest.mark.firmware
fh.skip_without_toolchain()

VALVES = hardware_profile.load().valve_pins


@pytest.fixture(scope="module")
def built() -> tuple[Path, Path]:
    return fh.build()


class Recorded:
    def __init__(self) -> None:
        self.events: list[LinkEvent] = []
        self.statuses: list[StatusFrame] = []
        self.lock = threading.Lock()

    def event(self, e: LinkEvent) -> None:
        with self.lock:
            self.events.append(e)

    def status(self, s: StatusFrame) -> None:
        with self.lock:
            self.statuses.append(s)

    def kinds(self) -> list[str]:
        with self.lock:
            return [e.kind for e in self.events]

    def of(self, kind: str) -> list[LinkEvent]:
        with self.lock:
            return [e for e in self.events if e.kind == kind]


@pytest.fixture
def rec() -> Recorded:
    return Recorded()


@pytest.fixture
def link(tmp_path: Path, rec: Recorded) -> Iterator[SerialLink]:
    # The simulated board does not reset when the port opens: no boot wait before HELLO.
    cfg = LinkConfig(port=str(tmp_path / "ttyUNO"), backoff_min_s=0.05, backoff_max_s=0.4,
                     boot_wait_s=0.0)
    lk = SerialLink(cfg, on_status=rec.status, on_event=rec.event).start()
    yield lk
    lk.close()


def test_missing_port_then_plug_unplug_replug(built: tuple[Path, Path], tmp_path: Path,
                                              link: SerialLink, rec: Recorded) -> None:
    elf, harness = built
    wait_for(lambda: "open_failed" in rec.kinds(), 5.0, "an open_failed event")
    assert "ttyUNO" in rec.events[0].message and "retrying" in rec.events[0].message
    assert rec.events[0].state is LinkState.DOWN
    assert link.state in (LinkState.DOWN, LinkState.CONNECTING)
    pattern = (0, 1, 0, 1, 0, 1)
    link.set_command(pattern, (1000, 2000, 3000))
    with fh.FirmwareHarness(elf, harness, tmp_path / "ttyUNO") as uno:
        wait_for(lambda: link.state is LinkState.UP, 5.0, "the link up")
        assert link.ready is not None and link.ready.firmware_version == (2, 0, 0)
        uno.wait_until(lambda ev: fh.valves_now(ev, VALVES) == pattern, 5.0, "the pattern")
        wait_for(lambda: link.last_status is not None and link.last_status.valves == pattern,
                 5.0, "a status with the pattern")
        assert link.last_status is not None
        assert link.last_status.signals == (1000, 2000, 3000)
    wait_for(lambda: "lost" in rec.kinds(), 5.0, "a lost event after unplugging")
    # Each event carries the state it was emitted in: "lost" only once the link is down.
    assert rec.of("lost")[0].state is LinkState.DOWN
    assert rec.of("ready")[0].state is LinkState.UP and rec.of("ready")[0].ready is not None
    assert link.ready is None, "the READY of a dropped link is cleared"
    with fh.FirmwareHarness(elf, harness, tmp_path / "ttyUNO") as uno2:
        uno2.wait_until(lambda ev: fh.valves_now(ev, VALVES) == pattern, 5.0, "the resumed pattern")
        assert link.counters.reconnects >= 1
        link.close()
        # The last frame written was the safe state: vented now, long before the 250 ms watchdog.
        events = uno2.wait_until(lambda ev: fh.valves_now(ev, VALVES) == (0,) * 6, 5.0, "safe")
        t_safe = fh.valve_timeline(events, VALVES)[-1][0]
        t_last = max(e.t_ns for e in events if e.kind == "delim" and e.t_ns < t_safe)
        assert t_safe - t_last < 20e6


def test_an_expired_command_streams_the_safe_state(built: tuple[Path, Path], tmp_path: Path,
                                                   link: SerialLink) -> None:
    elf, harness = built
    with fh.FirmwareHarness(elf, harness, tmp_path / "ttyUNO") as uno:
        wait_for(lambda: link.state is LinkState.UP, 5.0, "the link up")
        pattern = (1, 1, 1, 0, 0, 0)
        link.set_command(pattern, (0, 0, 0), valid_for_s=0.3)
        uno.wait_until(lambda ev: fh.valves_now(ev, VALVES) == pattern, 5.0, "the pattern")
        events = uno.wait_until(lambda ev: fh.valves_now(ev, VALVES) == (0,) * 6, 5.0, "expiry")
        assert link.current_command() == ((0,) * 6, (0, 0, 0))
        wait_for(lambda: link.last_status is not None and link.last_status.valves == (0,) * 6,
                 5.0, "a safe status")
        # The host's expiry vented the pins: a frame ends right before the vent, and the
        # firmware's own watchdog did not trip. Unless this loaded host went silent for the
        # firmware's 250 ms first (simulated time): then the watchdog vented, and a frame
        # after the vent must have left the pins safe (the pattern would have come back).
        t_vent = fh.valve_timeline(events, VALVES)[-1][0]
        delims = [e.t_ns for e in events if e.kind == "delim"]
        if t_vent - max(t for t in delims if t < t_vent) < 20e6:
            assert link.last_status is not None and not link.last_status.watchdog_tripped
        else:
            later = uno.wait_until(lambda ev: any(e.kind == "delim" and e.t_ns > t_vent
                                                  for e in ev), 5.0, "a frame after the vent")
            assert fh.valves_now(later, VALVES) == (0,) * 6


def test_refuses_invalid_commands_before_sending(link: SerialLink) -> None:
    with pytest.raises(ValueError, match="allowed"):
        link.set_command((1, 0, 1), (0, 0, 0))
    with pytest.raises(ValueError, match=r"0\.\.65535"):
        link.set_command((0,) * 6, (0, 70000, 0))
    assert link.current_command() == ((0,) * 6, (0, 0, 0))


class FakeBoard:
    """A pseudo-terminal: the link opens its slave with pyserial, the test plays the firmware on
    the master side (for the handshake's byte-exact behaviour, which simavr cannot show)."""

    def __init__(self) -> None:
        self.master, self._slave = pty.openpty()
        tty.setraw(self._slave)
        self.path = os.ttyname(self._slave)
        self.received = bytearray()
        self._cond = threading.Condition()
        self._stop = False
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while not self._stop:
            ready, _, _ = select.select([self.master], [], [], 0.05)
            if ready:
                try:
                    data = os.read(self.master, 4096)
                except OSError:
                    continue
                with self._cond:
                    self.received += data
                    self._cond.notify_all()

    def frames(self) -> list[P.Frame]:
        with self._cond:
            return list(P.StreamDecoder().feed(bytes(self.received)))

    def send(self, frame: P.Frame) -> None:
        os.write(self.master, P.encode(frame))

    def opener(self, cfg: LinkConfig) -> Any:
        return serial.Serial(self.path, cfg.baud, timeout=0, write_timeout=0.5)

    def close(self) -> None:
        self._stop = True
        self._thread.join(2)
        os.close(self.master)
        os.close(self._slave)


READY = P.ReadyFrame(0, (1, 0, 0), 0x01, 47331, 250)


@pytest.fixture
def board() -> Iterator[FakeBoard]:
    b = FakeBoard()
    yield b
    b.close()


def test_a_board_that_resets_on_open_is_heard_before_any_hello(board: FakeBoard,
                                                               rec: Recorded) -> None:
    """A real Uno resets when the port opens and sends READY by itself after the bootloader: the
    link listens (boot_wait_s, long here) and sends nothing into the bootloader's window."""
    cfg = LinkConfig(port=board.path, boot_wait_s=60.0, ready_timeout_s=60.0)
    lk = SerialLink(cfg, on_event=rec.event, opener=board.opener).start()
    try:
        wait_for(lambda: "opened" in rec.kinds(), 5.0, "the port opened")

        def up() -> bool:  # resent: the link flushes its input once after opening
            board.send(READY)
            return lk.state is LinkState.UP

        wait_for(up, 5.0, "the link up on the unsolicited READY")
        wait_for(lambda: any(isinstance(f, P.CommandFrame) for f in board.frames()), 5.0,
                 "the first command")
        assert not any(isinstance(f, P.HelloFrame) for f in board.frames()), board.received
    finally:
        lk.close()


def test_no_ready_is_reported_once_and_the_first_hello_starts_with_a_delimiter(
        board: FakeBoard, rec: Recorded) -> None:
    cfg = LinkConfig(port=board.path, boot_wait_s=0.0, ready_timeout_s=0.3, backoff_min_s=0.05)
    lk = SerialLink(cfg, on_event=rec.event, opener=board.opener).start()
    try:
        wait_for(lambda: len(rec.of("opened")) >= 2, 10.0, "a second attempt after no READY")
        assert rec.of("no_ready")[0].state is LinkState.DOWN
        assert "lost" not in rec.kinds(), rec.kinds()  # one event for one failure
        # A leading 0x00 ends any partial frame the firmware holds, so the HELLO is not lost.
        hello = P.encode(P.HelloFrame(1))
        assert bytes(board.received).startswith(b"\x00" + hello), bytes(board.received[:20])
    finally:
        lk.close()


def test_host_decoder_counters_accumulate_across_reconnects(board: FakeBoard,
                                                            rec: Recorded) -> None:
    cfg = LinkConfig(port=board.path, boot_wait_s=0.0, status_timeout_s=0.3, backoff_min_s=0.05)
    lk = SerialLink(cfg, on_event=rec.event, opener=board.opener).start()
    try:
        wait_for(lambda: any(isinstance(f, P.HelloFrame) for f in board.frames()), 5.0, "HELLO")
        board.send(READY)
        wait_for(lambda: lk.state is LinkState.UP, 5.0, "the link up")
        os.write(board.master, b"\x05\x01\x02\x03\x04\x00")  # a 4-byte frame: framing
        wait_for(lambda: lk.decoder_counters.framing_errors == 1, 5.0, "the framing error")
        # No status: the link drops after status_timeout_s and opens the port again.
        hellos = sum(isinstance(f, P.HelloFrame) for f in board.frames())
        wait_for(lambda: "lost" in rec.kinds() and len(rec.of("opened")) >= 2
                 and sum(isinstance(f, P.HelloFrame) for f in board.frames()) > hellos, 10.0,
                 "a HELLO on the second connection")
        board.send(READY)
        wait_for(lambda: lk.counters.reconnects == 1, 5.0, "the second READY")
        assert lk.decoder_counters.framing_errors == 1
        assert lk.decoder_counters.good_frames >= 2  # both READYs
    finally:
        lk.close()


def test_the_safe_frame_on_close_follows_a_delimiter(board: FakeBoard, rec: Recorded) -> None:
    """close() writes 0x00 then the safe frame: bytes of a write cut off mid-frame (a signal in
    the middle of set_command) cannot merge with it and make the firmware drop it."""
    cfg = LinkConfig(port=board.path, boot_wait_s=0.0)
    lk = SerialLink(cfg, on_event=rec.event, opener=board.opener).start()
    wait_for(lambda: any(isinstance(f, P.HelloFrame) for f in board.frames()), 5.0, "HELLO")
    board.send(READY)
    wait_for(lambda: lk.state is LinkState.UP, 5.0, "the link up")
    lk.set_command((1, 0, 0, 0, 0, 1), (100, 200, 300))
    wait_for(lambda: any(isinstance(f, P.CommandFrame) and f.valves[0] == 1
                         for f in board.frames()), 5.0, "the command")
    lk.close()
    wait_for(lambda: board.frames()[-1] == P.CommandFrame(
        board.frames()[-1].seq, (0,) * 6, (0, 0, 0)), 5.0, "the safe frame last")
    last = board.frames()[-1]
    assert bytes(board.received).endswith(b"\x00\x00" + P.encode(last))
