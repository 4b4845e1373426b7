"""Host side of the serial protocol in firmware/PROTOCOL.md: frames to bytes and back. No ROS.

A frame is `version, type, seq, body, crc16` (CRC-16/CCITT-FALSE, big-endian), COBS-encoded and
ended by one 0x00 byte, so a receiver resynchronises at the next zero whatever came before it.
Pressures travel as the regulator output stage's signal, 0..65535 = 0..100 % of full scale; the
hardware profile maps pascals to it.
"""

from __future__ import annotations

import binascii
import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

from snake_msgs_py.robot import N_REGULATORS as N_REGULATORS
from snake_msgs_py.robot import N_VALVES as N_VALVES

PROTOCOL_VERSION = 2
DELIMITER = 0x00
SIGNAL_FULL_SCALE = 0xFFFF
#: Largest decoded frame (header + body + CRC) either side accepts; longer ones are framing errors.
MAX_FRAME = 48
#: Largest encoded block (COBS adds one byte per 254, so one here); a longer block between two
#: delimiters is one framing error. The firmware's MAX_ENCODED and PROTOCOL.md say the same.
MAX_ENCODED = MAX_FRAME + 1

TYPE_COMMAND = 0x01
TYPE_HELLO = 0x02
TYPE_READY = 0x81
TYPE_STATUS = 0x82

#: Status flags: outputs held safe (no valid command for the timeout, or none since reset), and
#: the last command had a signal above the firmware's compile-time maximum.
FLAG_WATCHDOG = 0x01
FLAG_CLAMPED = 0x02
#: The firmware's 10-bit ADC: a monitor reading is 0..MONITOR_FULL_SCALE counts of its reference.
MONITOR_FULL_SCALE = 1023

_HEADER = struct.Struct("<BBB")
_COMMAND = struct.Struct("<B3H")
_READY = struct.Struct("<BBBBHH")
_STATUS = struct.Struct("<BB3HB6I3H")


class ProtocolError(ValueError):
    """Bytes that are not a valid frame; the message says what is wrong."""


class FramingError(ProtocolError):
    """COBS decoding failed or the frame is too short or too long."""


class CrcError(ProtocolError):
    """The frame's CRC does not match its contents."""


class RejectedFrameError(ProtocolError):
    """A well-formed frame of an unknown version or type, or with a body of the wrong length."""


def crc16(data: bytes | bytearray, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF): detects every 1-, 2- and odd-bit error.

    The standard library's binascii.crc_hqx is this CRC (XMODEM's table, here with init
    0xFFFF), in C.
    """
    return binascii.crc_hqx(bytes(data), crc)


def cobs_encode(data: bytes | bytearray) -> bytes:
    """Consistent-overhead byte stuffing: the result has no zero byte."""
    out = bytearray([0])
    code_at, code = 0, 1
    for byte in data:
        if byte == 0:
            out[code_at] = code
            code_at, code = len(out), 1
            out.append(0)
        else:
            out.append(byte)
            code += 1
            if code == 0xFF:
                out[code_at] = code
                code_at, code = len(out), 1
                out.append(0)
    out[code_at] = code
    return bytes(out)


def cobs_decode(data: bytes | bytearray) -> bytes:
    """Inverse of cobs_encode; FramingError if `data` is not a valid COBS block."""
    out = bytearray()
    i = 0
    while i < len(data):
        code = data[i]
        if code == 0:
            raise FramingError("zero byte inside a COBS block")
        end = i + code
        if end > len(data):
            raise FramingError(f"COBS code {code} at offset {i} runs past the end ({len(data)})")
        block = data[i + 1:end]
        if 0 in block:
            raise FramingError("zero byte inside a COBS block")
        out += block
        i = end
        if code != 0xFF and i < len(data):
            out.append(0)
    return bytes(out)


@dataclass(frozen=True)
class CommandFrame:
    """Host to firmware: six valve bits and three regulator signals (0..65535)."""

    seq: int
    valves: tuple[int, ...]
    signals: tuple[int, ...]


@dataclass(frozen=True)
class HelloFrame:
    """Host to firmware: please send READY (for boards that do not reset when the port opens)."""

    seq: int


@dataclass(frozen=True)
class ReadyFrame:
    """Firmware to host after reset or HELLO."""

    seq: int
    firmware_version: tuple[int, int, int]
    reset_cause: int
    max_signal: int
    command_timeout_ms: int

    @property
    def firmware_version_str(self) -> str:
        return ".".join(str(v) for v in self.firmware_version)


@dataclass(frozen=True)
class StatusFrame:
    """Firmware to host: what the outputs are now and what the firmware has received."""

    seq: int
    ack_seq: int
    valves: tuple[int, ...]
    signals: tuple[int, ...]
    flags: int
    good_frames: int
    crc_errors: int
    framing_errors: int
    overruns: int
    rejected: int
    uptime_ms: int
    #: Regulator i's monitor output as the firmware's ADC read it: raw counts 0..1023 of the
    #: ADC reference (5 V on the Uno), converted at most about 1 ms before uptime_ms. Pascals
    #: come from the hardware profile (HardwareProfile.monitor_pa), not from the protocol.
    monitor_counts: tuple[int, ...] = (0,) * N_REGULATORS

    @property
    def watchdog_tripped(self) -> bool:
        return bool(self.flags & FLAG_WATCHDOG)


Frame = CommandFrame | HelloFrame | ReadyFrame | StatusFrame


def _bits_to_valves(bits: int) -> tuple[int, ...]:
    return tuple((bits >> k) & 1 for k in range(N_VALVES))


def duty_of_signal(signal: int) -> int:
    """The 8-bit PWM duty the firmware writes for `signal`: round(signal * 255 / 65535)."""
    return (signal * 255 + SIGNAL_FULL_SCALE // 2) // SIGNAL_FULL_SCALE


def _valves_to_bits(valves: Sequence[int]) -> int:
    # type() is int: True and 1.0 compare equal to 1 but are not valve states.
    if len(valves) != N_VALVES or any(type(v) is not int or v not in (0, 1) for v in valves):
        raise ValueError(f"valves {list(valves)!r}: exactly {N_VALVES} values of 0 or 1 allowed")
    return sum(int(v) << k for k, v in enumerate(valves))


def _check_signals(signals: Sequence[int]) -> tuple[int, ...]:
    if len(signals) != N_REGULATORS or any(
            type(s) is not int or not 0 <= s <= SIGNAL_FULL_SCALE for s in signals):
        raise ValueError(f"signals {list(signals)!r}: exactly {N_REGULATORS} integers "
                         f"0..{SIGNAL_FULL_SCALE} allowed")
    return tuple(signals)


def _check_counts(counts: Sequence[int]) -> tuple[int, ...]:
    if len(counts) != N_REGULATORS or any(
            type(c) is not int or not 0 <= c <= MONITOR_FULL_SCALE for c in counts):
        raise ValueError(f"monitor_counts {list(counts)!r}: exactly {N_REGULATORS} integers "
                         f"0..{MONITOR_FULL_SCALE} allowed")
    return tuple(counts)


def _wrap(ftype: int, seq: int, body: bytes, version: int = PROTOCOL_VERSION) -> bytes:
    raw = _HEADER.pack(version, ftype, seq & 0xFF) + body
    raw += struct.pack(">H", crc16(raw))
    return cobs_encode(raw) + bytes([DELIMITER])


def encode(frame: Frame) -> bytes:
    """Wire bytes of `frame`, delimiter included."""
    if isinstance(frame, CommandFrame):
        body = _COMMAND.pack(_valves_to_bits(frame.valves), *_check_signals(frame.signals))
        return _wrap(TYPE_COMMAND, frame.seq, body)
    if isinstance(frame, HelloFrame):
        return _wrap(TYPE_HELLO, frame.seq, b"")
    if isinstance(frame, ReadyFrame):
        return _wrap(TYPE_READY, frame.seq, _READY.pack(*frame.firmware_version, frame.reset_cause,
                                                        frame.max_signal, frame.command_timeout_ms))
    body = _STATUS.pack(frame.ack_seq, _valves_to_bits(frame.valves), *frame.signals, frame.flags,
                        frame.good_frames, frame.crc_errors, frame.framing_errors, frame.overruns,
                        frame.rejected, frame.uptime_ms, *_check_counts(frame.monitor_counts))
    return _wrap(TYPE_STATUS, frame.seq, body)


_BODY_SIZE = {TYPE_COMMAND: _COMMAND.size, TYPE_HELLO: 0, TYPE_READY: _READY.size,
              TYPE_STATUS: _STATUS.size}


def decode_frame(block: bytes | bytearray) -> Frame:
    """Decode one COBS block (without its delimiter) or raise the matching ProtocolError."""
    raw = cobs_decode(block)
    if len(raw) < _HEADER.size + 2 or len(raw) > MAX_FRAME:
        raise FramingError(f"frame of {len(raw)} bytes; allowed {_HEADER.size + 2}..{MAX_FRAME}")
    (crc,) = struct.unpack(">H", raw[-2:])
    if crc16(raw[:-2]) != crc:
        raise CrcError(f"CRC 0x{crc:04x} does not match contents 0x{crc16(raw[:-2]):04x}")
    version, ftype, seq = _HEADER.unpack_from(raw)
    body = raw[_HEADER.size:-2]
    if version != PROTOCOL_VERSION:
        raise RejectedFrameError(f"protocol version {version}; this side speaks {PROTOCOL_VERSION}")
    if ftype not in _BODY_SIZE:
        raise RejectedFrameError(f"unknown frame type 0x{ftype:02x}")
    if len(body) != _BODY_SIZE[ftype]:
        raise RejectedFrameError(f"type 0x{ftype:02x} body of {len(body)} bytes; "
                            f"{_BODY_SIZE[ftype]} expected")
    if ftype == TYPE_COMMAND:
        bits, *signals = _COMMAND.unpack(body)
        if bits >> N_VALVES:
            raise RejectedFrameError(f"valve bits 0x{bits:02x}: only the low {N_VALVES} may be set")
        return CommandFrame(seq, _bits_to_valves(bits), tuple(signals))
    if ftype == TYPE_HELLO:
        return HelloFrame(seq)
    if ftype == TYPE_READY:
        major, minor, patch, cause, max_signal, timeout_ms = _READY.unpack(body)
        return ReadyFrame(seq, (major, minor, patch), cause, max_signal, timeout_ms)
    (ack, bits, s0, s1, s2, flags, good, crc_errors, framing, overruns, rejected, uptime,
     m0, m1, m2) = _STATUS.unpack(body)
    if max(m0, m1, m2) > MONITOR_FULL_SCALE:
        raise RejectedFrameError(f"monitor counts {[m0, m1, m2]}: allowed 0..{MONITOR_FULL_SCALE}")
    return StatusFrame(seq, ack, _bits_to_valves(bits), (s0, s1, s2), flags, good, crc_errors,
                       framing, overruns, rejected, uptime, (m0, m1, m2))


@dataclass
class DecoderCounters:
    """What a StreamDecoder has seen, by kind; the same kinds the firmware counts."""

    good_frames: int = 0
    crc_errors: int = 0
    framing_errors: int = 0
    rejected: int = 0
    last_error: str = ""


@dataclass
class StreamDecoder:
    """Splits a byte stream at delimiters and decodes each block; bad ones are counted, skipped."""

    counters: DecoderCounters = field(default_factory=DecoderCounters)
    _buf: bytearray = field(default_factory=bytearray)
    _overflow: bool = False

    def feed(self, data: bytes | bytearray) -> Iterator[Frame]:
        """Yield every complete valid frame in `data` (plus what earlier calls left over)."""
        for chunk_end in _split_points(data):
            piece, done = chunk_end
            if not self._overflow:
                self._buf += piece
                if len(self._buf) > MAX_ENCODED:
                    self._overflow = True
                    self._buf.clear()
            if not done:
                continue
            overflow, block = self._overflow, bytes(self._buf)
            self._buf.clear()
            self._overflow = False
            if overflow:
                self._count(FramingError(f"frame longer than {MAX_FRAME} bytes"))
                continue
            if not block:
                continue
            try:
                frame = decode_frame(block)
            except ProtocolError as err:
                self._count(err)
                continue
            self.counters.good_frames += 1
            yield frame

    def _count(self, err: ProtocolError) -> None:
        self.counters.last_error = str(err)
        if isinstance(err, CrcError):
            self.counters.crc_errors += 1
        elif isinstance(err, FramingError):
            self.counters.framing_errors += 1
        else:
            self.counters.rejected += 1


def _split_points(data: bytes | bytearray) -> Iterator[tuple[bytes, bool]]:
    """(piece, ends_with_delimiter) pieces of `data`, delimiters removed."""
    start = 0
    while True:
        end = data.find(DELIMITER, start)
        if end < 0:
            if start < len(data):
                yield bytes(data[start:]), False
            return
        yield bytes(data[start:end]), True
        start = end + 1
