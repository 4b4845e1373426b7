"""The serial link to the valve firmware: open the port, HELLO until READY, stream commands at a
steady rate, parse STATUS, notice a lost port or a silent board, and reconnect with backoff.
No ROS: the bridge node only feeds commands in and takes events and statuses out.

One thread owns the port's reading and reconnecting; commands may be set from any thread and are
written at once (lowest latency) and then repeated every period (the firmware's heartbeat).

States: DOWN (no port open), CONNECTING (port open, waiting for READY), UP (READY received,
streaming). `state` is always set before the event that reports the change is emitted, and every
event carries the state it was emitted in.
"""

from __future__ import annotations

import contextlib
import enum
import os
import select
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import serial

from snake_control.hardware import protocol
from snake_control.hardware.protocol import CommandFrame, HelloFrame, ReadyFrame, StatusFrame


class LinkState(enum.Enum):
    DOWN = "down"
    CONNECTING = "connecting"
    UP = "up"


class LinkLostError(Exception):
    """The port went away, or the firmware stopped answering."""


class NoReadyError(LinkLostError):
    """The port opened but no READY came within the timeout."""


#: A READY max_signal this much below the host's highest signal is still a match (float rounding).
MAX_SIGNAL_TOLERANCE = 1


@dataclass(frozen=True)
class LinkConfig:
    port: str
    baud: int = 115200
    command_period_s: float = 0.02
    hello_period_s: float = 0.25
    #: Listen this long after opening for the READY a freshly reset board sends by itself before
    #: the first HELLO: opening a real Uno resets it (DTR) and Optiboot owns the UART for about
    #: 1.8 s; bytes sent then go to the bootloader. 0 for boards that do not reset on open.
    boot_wait_s: float = 2.0
    #: After boot_wait_s, HELLO every hello_period_s for this long before giving up (no_ready).
    ready_timeout_s: float = 3.0
    #: No STATUS this long (the firmware sends one every 50 ms): the link is dead, reconnect.
    status_timeout_s: float = 0.5
    backoff_min_s: float = 0.1
    backoff_max_s: float = 1.0
    #: The highest signal this host may command (the profile's max setpoint). A READY whose
    #: max_signal is lower (beyond MAX_SIGNAL_TOLERANCE) is a firmware built for another
    #: regulator or limit: the link then streams only the safe state (`mismatch` event,
    #: `refusal` says why) until a matching firmware says READY. 0: no check.
    required_max_signal: int = 0


@dataclass(frozen=True)
class LinkEvent:
    """Something the operator should hear about: kind is opened, ready, mismatch, lost,
    open_failed, no_ready or firmware_reset; `state` is the link state when it was emitted and
    `ready` the READY that a ready, mismatch or firmware_reset event is about."""

    kind: str
    message: str
    state: LinkState = LinkState.DOWN
    ready: ReadyFrame | None = None


@dataclass
class HostCounters:
    """What the host side did; reconnects counts READYs (handshakes) after the first."""

    frames_sent: int = 0
    write_errors: int = 0
    reconnects: int = 0
    firmware_resets: int = 0


SAFE_VALVES = (0,) * protocol.N_VALVES
SAFE_SIGNALS = (0,) * protocol.N_REGULATORS

Opener = Callable[[LinkConfig], Any]


def open_serial(config: LinkConfig) -> serial.Serial:
    """A non-blocking pyserial port; exclusive, so two bridges cannot share one board."""
    return serial.Serial(config.port, config.baud, timeout=0, write_timeout=0.5, exclusive=True)


class SerialLink:
    """Keeps one firmware link alive until close(); see the module docstring."""

    def __init__(self, config: LinkConfig, *,
                 on_status: Callable[[StatusFrame], None] | None = None,
                 on_event: Callable[[LinkEvent], None] | None = None,
                 opener: Opener = open_serial, clock: Callable[[], float] = time.monotonic,
                 ) -> None:
        self.config = config
        self._on_status = on_status or (lambda s: None)
        self._on_event = on_event or (lambda e: None)
        self._opener = opener
        self._clock = clock
        self.state = LinkState.DOWN
        #: The READY of the current connection; None while the link is not up.
        self.ready: ReadyFrame | None = None
        #: Why commands are not streamed (a firmware/profile mismatch), or None.
        self.refusal: str | None = None
        self.last_status: StatusFrame | None = None
        self.last_status_at: float | None = None
        self.counters = HostCounters()
        #: The host decoder's counters, accumulated over every connection since start.
        self.decoder_counters = protocol.DecoderCounters()
        self._handshakes = 0
        self._lock = threading.Lock()          # guards the command, seq, port writes
        self._port: Any = None
        self._valves: tuple[int, ...] = SAFE_VALVES
        self._signals: tuple[int, ...] = SAFE_SIGNALS
        self._expires_at: float | None = None
        self._seq = 0
        self._last_send = -1e9
        self._stop = threading.Event()
        self._closed = False
        self._wake_r, self._wake_w = os.pipe()
        self._thread = threading.Thread(target=self._run, name="serial-link", daemon=True)

    # --- API ------------------------------------------------------------------------------

    def start(self) -> SerialLink:
        self._thread.start()
        return self

    def set_command(self, valves: Sequence[int], signals: Sequence[int],
                    valid_for_s: float | None = None) -> None:
        """Command to stream from now on; after `valid_for_s` without a new one, the safe state."""
        frame = CommandFrame(0, tuple(valves), tuple(signals))
        protocol.encode(frame)  # validates before anything is stored
        with self._lock:
            self._valves, self._signals = frame.valves, frame.signals
            self._expires_at = None if valid_for_s is None else self._clock() + valid_for_s
            if self.state is LinkState.UP and self._port is not None:
                # A failing write is the link thread's to notice and report.
                with contextlib.suppress(serial.SerialException, OSError):
                    self._send_locked(self._port)

    def current_command(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """What is streamed now: the last command, or the safe state once it expired."""
        with self._lock:
            return self._current_locked()

    def close(self, send_safe: bool = True, timeout: float = 5.0) -> None:
        """Stop streaming; with send_safe, the last frame written is all vented, zero signals."""
        if self._closed:
            return
        self._closed = True
        with self._lock:
            if send_safe:
                self._valves, self._signals, self._expires_at = SAFE_VALVES, SAFE_SIGNALS, None
        self._stop.set()
        with contextlib.suppress(OSError):
            os.write(self._wake_w, b"x")
        if self._thread.is_alive():
            self._thread.join(timeout)
        for fd in (self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                os.close(fd)

    @property
    def status_age_s(self) -> float | None:
        return None if self.last_status_at is None else self._clock() - self.last_status_at

    # --- the link thread ----------------------------------------------------------------------

    def _event(self, kind: str, message: str, ready: ReadyFrame | None = None) -> None:
        self._on_event(LinkEvent(kind, message, self.state, ready))

    def _run(self) -> None:
        backoff = self.config.backoff_min_s
        first = True
        while not self._stop.is_set():
            try:
                port = self._opener(self.config)
            except (serial.SerialException, OSError, ValueError) as exc:
                if first or backoff < self.config.backoff_max_s:
                    self._event("open_failed", f"cannot open {self.config.port}: {exc}; "
                                               f"retrying in {backoff:g} s")
                first = False
                self._sleep(backoff)
                backoff = min(2 * backoff, self.config.backoff_max_s)
                continue
            first = False
            self.state = LinkState.CONNECTING
            self._event("opened", f"opened {self.config.port} at {self.config.baud} baud")
            # One decoder per connection (a new port starts a new stream), one set of counters.
            decoder = protocol.StreamDecoder(self.decoder_counters)
            try:
                self._handshake(port, decoder)
                backoff = self.config.backoff_min_s
                self._stream(port, decoder)
            except NoReadyError as exc:
                self._drop(port)
                self._event("no_ready", f"{exc}; closing the port and retrying")
            except (LinkLostError, serial.SerialException, OSError) as exc:
                self._drop(port)
                if not self._stop.is_set():
                    self._event("lost", f"link on {self.config.port} lost: {exc}")
            finally:
                self._drop(port)
            if not self._stop.is_set():
                self._sleep(backoff)
                backoff = min(2 * backoff, self.config.backoff_max_s)

    def _drop(self, port: Any) -> None:
        """Link down, before anyone hears of it: safe frame if closing, state DOWN, port closed."""
        with self._lock:
            if self._stop.is_set() and self.state is LinkState.UP:
                self._write_safe_locked(port)
            self._port = None
            self.state = LinkState.DOWN
            self.ready = None
        with contextlib.suppress(Exception):
            port.close()

    def _sleep(self, seconds: float) -> None:
        select.select([self._wake_r], [], [], seconds)

    def _read(self, port: Any, decoder: protocol.StreamDecoder,
              wait_s: float) -> list[protocol.Frame]:
        ready, _, _ = select.select([port.fileno(), self._wake_r], [], [], max(0.0, wait_s))
        if port.fileno() not in ready:
            return []
        data = port.read(4096)
        if not data:
            raise LinkLostError("port readable but no data: device gone")
        return list(decoder.feed(data))

    def _handshake(self, port: Any, decoder: protocol.StreamDecoder) -> None:
        """Listen boot_wait_s for the READY of a board that reset on open, then HELLO until one
        comes or ready_timeout_s passes."""
        port.reset_input_buffer()
        start = self._clock()
        next_hello = start + self.config.boot_wait_s
        deadline = next_hello + self.config.ready_timeout_s
        first_hello = True
        while not self._stop.is_set():
            now = self._clock()
            if now >= deadline:
                raise NoReadyError(f"no READY from {self.config.port} within "
                                   f"{deadline - start:g} s")
            if now >= next_hello:
                hello = protocol.encode(HelloFrame(self._next_seq()))
                if first_hello:
                    # A leading delimiter ends whatever partial frame the firmware holds (bytes
                    # of an earlier session cut off mid-frame), so this HELLO is not swallowed.
                    hello = bytes([protocol.DELIMITER]) + hello
                    first_hello = False
                with self._lock:
                    self._write_locked(port, hello)
                next_hello = now + self.config.hello_period_s
            for frame in self._read(port, decoder, min(next_hello, deadline) - now):
                if isinstance(frame, ReadyFrame):
                    self._got_ready(frame, port)
                    return
        raise LinkLostError("closing")

    def _check_ready(self, frame: ReadyFrame) -> None:
        need = self.config.required_max_signal
        if need > frame.max_signal + MAX_SIGNAL_TOLERANCE:
            self.refusal = (f"firmware max signal {frame.max_signal} is below the {need} this "
                            "host may command: the firmware was built for another regulator or "
                            "limit; streaming only the safe state")
        else:
            self.refusal = None

    def _got_ready(self, frame: ReadyFrame, port: Any) -> None:
        self._handshakes += 1
        if self._handshakes > 1:
            self.counters.reconnects += 1
        self.last_status_at = self._clock()
        with self._lock:
            self._check_ready(frame)
            self.ready = frame
            self._port = port
            self.state = LinkState.UP
            self._send_locked(port)
        self._event("ready", f"firmware {frame.firmware_version_str} ready on {self.config.port} "
                             f"(protocol {protocol.PROTOCOL_VERSION}, reset cause "
                             f"0x{frame.reset_cause:02x}, max signal {frame.max_signal})", frame)
        if self.refusal is not None:
            self._event("mismatch", self.refusal, frame)

    def _stream(self, port: Any, decoder: protocol.StreamDecoder) -> None:
        period = self.config.command_period_s
        while not self._stop.is_set():
            now = self._clock()
            with self._lock:
                if now - self._last_send >= period:
                    self._send_locked(port)
                next_send = self._last_send + period
            assert self.last_status_at is not None
            if now - self.last_status_at > self.config.status_timeout_s:
                raise LinkLostError(f"no status for {now - self.last_status_at:.2f} s")
            for frame in self._read(port, decoder, min(next_send - now, 0.05)):
                if isinstance(frame, StatusFrame):
                    self.last_status, self.last_status_at = frame, self._clock()
                    self._on_status(frame)
                elif isinstance(frame, ReadyFrame):
                    self.counters.firmware_resets += 1
                    with self._lock:
                        was_refused = self.refusal
                        self._check_ready(frame)
                        self.ready = frame
                    self._event("firmware_reset", "firmware announced READY again (reset cause "
                                f"0x{frame.reset_cause:02x}); streaming on", frame)
                    if self.refusal is not None and self.refusal != was_refused:
                        self._event("mismatch", self.refusal, frame)

    # --- writing (caller holds self._lock) ------------------------------------------------------

    def _next_seq(self) -> int:
        self._seq = (self._seq + 1) & 0xFF
        return self._seq

    def _current_locked(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        if self.refusal is not None or (
                self._expires_at is not None and self._clock() > self._expires_at):
            return SAFE_VALVES, SAFE_SIGNALS
        return self._valves, self._signals

    def _send_locked(self, port: Any) -> None:
        valves, signals = self._current_locked()
        self._write_locked(port, protocol.encode(CommandFrame(self._next_seq(), valves, signals)))

    def _write_safe_locked(self, port: Any) -> None:
        # The leading delimiter: a write that a signal cut off mid-frame must not swallow it.
        frame = protocol.encode(CommandFrame(self._next_seq(), SAFE_VALVES, SAFE_SIGNALS))
        with contextlib.suppress(Exception):
            port.write(bytes([protocol.DELIMITER]) + frame)
            port.flush()
            self.counters.frames_sent += 1

    def _write_locked(self, port: Any, data: bytes) -> None:
        try:
            port.write(data)
        except (serial.SerialException, OSError):
            self.counters.write_errors += 1
            raise
        self.counters.frames_sent += 1
        self._last_send = self._clock()
