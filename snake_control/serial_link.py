"""The serial link to the valve firmware: open the port, HELLO until READY, stream commands at a
steady rate, parse STATUS, notice a lost port or a silent board, and reconnect with backoff.
No ROS: the bridge node only feeds commands in and takes events and statuses out.

One thread owns the port's reading and reconnecting; commands may be set from any thread and are
written at once (lowest latency) and then repeated every period (the firmware's heartbeat).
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

from snake_control import protocol
from snake_control.protocol import CommandFrame, HelloFrame, ReadyFrame, StatusFrame


class LinkState(enum.Enum):
    DOWN = "down"
    CONNECTING = "connecting"
    UP = "up"


class LinkLostError(Exception):
    """The port went away, or the firmware stopped answering."""


@dataclass(frozen=True)
class LinkConfig:
    port: str
    baud: int = 115200
    command_period_s: float = 0.02
    hello_period_s: float = 0.25
    ready_timeout_s: float = 3.0
    #: No STATUS this long (the firmware sends one every 50 ms): the link is dead, reconnect.
    status_timeout_s: float = 0.5
    backoff_min_s: float = 0.1
    backoff_max_s: float = 1.0


@dataclass(frozen=True)
class LinkEvent:
    """Something the operator should hear about: kind is opened, ready, lost, open_failed,
    no_ready or firmware_reset."""

    kind: str
    message: str


@dataclass
class HostCounters:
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
        self.ready: ReadyFrame | None = None
        self.last_status: StatusFrame | None = None
        self.last_status_at: float | None = None
        self.counters = HostCounters()
        self.decoder_counters = protocol.DecoderCounters()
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

    def _event(self, kind: str, message: str) -> None:
        self._on_event(LinkEvent(kind, message))

    def _run(self) -> None:
        backoff = self.config.backoff_min_s
        first = True
        while not self._stop.is_set():
            self.state = LinkState.CONNECTING
            try:
                port = self._opener(self.config)
            except (serial.SerialException, OSError, ValueError) as exc:
                if first or backoff < self.config.backoff_max_s:
                    self._event("open_failed", f"cannot open {self.config.port}: {exc}; "
                                               f"retrying in {backoff:g} s")
                first = False
                self.state = LinkState.DOWN
                self._sleep(backoff)
                backoff = min(2 * backoff, self.config.backoff_max_s)
                continue
            first = False
            self._event("opened", f"opened {self.config.port} at {self.config.baud} baud")
            try:
                self._handshake(port)
                backoff = self.config.backoff_min_s
                self._stream(port)
            except (LinkLostError, serial.SerialException, OSError) as exc:
                if not self._stop.is_set():
                    self._event("lost", f"link on {self.config.port} lost: {exc}")
            finally:
                with self._lock:
                    if self._stop.is_set() and self.state is LinkState.UP:
                        self._write_safe_locked(port)
                    self._port = None
                    self.state = LinkState.DOWN
                with contextlib.suppress(Exception):
                    port.close()
            if not self._stop.is_set():
                self.counters.reconnects += 1
                self._sleep(backoff)
                backoff = min(2 * backoff, self.config.backoff_max_s)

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
        frames = list(decoder.feed(data))
        self.decoder_counters = decoder.counters
        return frames

    def _handshake(self, port: Any) -> None:
        port.reset_input_buffer()
        decoder = protocol.StreamDecoder()
        deadline = self._clock() + self.config.ready_timeout_s
        next_hello = self._clock()
        while not self._stop.is_set():
            now = self._clock()
            if now >= deadline:
                self._event("no_ready", f"no READY from {self.config.port} within "
                                        f"{self.config.ready_timeout_s:g} s")
                raise LinkLostError("no READY")
            if now >= next_hello:
                with self._lock:
                    self._write_locked(port, protocol.encode(HelloFrame(self._next_seq())))
                next_hello = now + self.config.hello_period_s
            for frame in self._read(port, decoder, min(next_hello, deadline) - now):
                if isinstance(frame, ReadyFrame):
                    self._got_ready(frame, port)
                    return
        raise LinkLostError("closing")

    def _got_ready(self, frame: ReadyFrame, port: Any) -> None:
        self.ready = frame
        self.last_status_at = self._clock()
        with self._lock:
            self._port = port
            self.state = LinkState.UP
            self._send_locked(port)
        self._event("ready", f"firmware {frame.firmware_version_str} ready on {self.config.port} "
                             f"(protocol {protocol.PROTOCOL_VERSION}, reset cause "
                             f"0x{frame.reset_cause:02x}, max signal {frame.max_signal})")

    def _stream(self, port: Any) -> None:
        decoder = protocol.StreamDecoder()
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
                    self.ready = frame
                    self._event("firmware_reset", f"firmware announced READY again (reset cause "
                                                  f"0x{frame.reset_cause:02x}); streaming on")

    # --- writing (caller holds self._lock) ------------------------------------------------------

    def _next_seq(self) -> int:
        self._seq = (self._seq + 1) & 0xFF
        return self._seq

    def _current_locked(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        if self._expires_at is not None and self._clock() > self._expires_at:
            return SAFE_VALVES, SAFE_SIGNALS
        return self._valves, self._signals

    def _send_locked(self, port: Any) -> None:
        valves, signals = self._current_locked()
        self._write_locked(port, protocol.encode(CommandFrame(self._next_seq(), valves, signals)))

    def _write_safe_locked(self, port: Any) -> None:
        with contextlib.suppress(Exception):
            port.write(protocol.encode(CommandFrame(self._next_seq(), SAFE_VALVES, SAFE_SIGNALS)))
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
