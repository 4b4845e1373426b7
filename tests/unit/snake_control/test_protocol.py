"""The host codec (snake_control.hardware.protocol): round trips, errors, resynchronisation."""

from __future__ import annotations

import random
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from snake_control.hardware import protocol as P  # noqa: N812 - short name for a codec used everywhere

valves = st.tuples(*[st.integers(0, 1)] * P.N_VALVES)
signals = st.tuples(*[st.integers(0, P.SIGNAL_FULL_SCALE)] * P.N_REGULATORS)
seqs = st.integers(0, 255)
u32 = st.integers(0, 2**32 - 1)

commands = st.builds(P.CommandFrame, seqs, valves, signals)
counts = st.tuples(*[st.integers(0, P.MONITOR_FULL_SCALE)] * P.N_REGULATORS)
statuses = st.builds(P.StatusFrame, seqs, seqs, valves, signals, st.integers(0, 3),
                     u32, u32, u32, u32, u32, u32, monitor_counts=counts)
readies = st.builds(P.ReadyFrame, seqs, st.tuples(seqs, seqs, seqs), seqs,
                    st.integers(0, 65535), st.integers(0, 65535))
frames = st.one_of(commands, statuses, readies, st.builds(P.HelloFrame, seqs))


def test_crc_is_ccitt_false() -> None:
    assert P.crc16(b"123456789") == 0x29B1  # the catalogue check value
    assert P.crc16(b"") == 0xFFFF


def _crc16_bitwise(data: bytes) -> int:
    """CRC-16/CCITT-FALSE bit by bit, as the catalogue defines it: an oracle for P.crc16."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


@given(st.binary(max_size=300))
def test_crc_matches_the_definition_and_the_standard_library(data: bytes) -> None:
    import binascii

    assert P.crc16(data) == _crc16_bitwise(data) == binascii.crc_hqx(data, 0xFFFF)
    # chaining: the CRC of a whole is the CRC of its second part from the first part's CRC
    half = len(data) // 2
    assert P.crc16(data[half:], P.crc16(data[:half])) == P.crc16(data)


@given(st.binary(max_size=600))
def test_cobs_round_trip_has_no_zero(data: bytes) -> None:
    enc = P.cobs_encode(data)
    assert 0 not in enc
    assert P.cobs_decode(enc) == data


def _ends_in_a_full_block(data: bytes) -> bool:
    """Whether `data` ends with a zero-free run of a multiple of 254 bytes (not empty)."""
    run = len(data) - (data.rfind(0) + 1)
    return run > 0 and run % 254 == 0


@given(st.one_of(st.binary(max_size=600),
                 st.lists(st.sampled_from([0, 1, 0xFF]), max_size=600).map(bytes),
                 st.integers(1, 3).map(lambda n: b"\x07" * (254 * n))))
@settings(max_examples=300)
def test_cobs_matches_the_pypi_cobs_package(data: bytes) -> None:
    """The PyPI `cobs` package as the oracle: the same encoding (ours adds one empty block,
    0x01, after a final full 254-byte block: a valid encoding both decoders read), and each
    decoder reads the other's output."""
    from cobs import cobs

    ours, theirs = P.cobs_encode(data), cobs.encode(data)
    if _ends_in_a_full_block(data):
        assert ours == theirs + b"\x01", data
    else:
        assert ours == theirs, data
    assert cobs.decode(ours) == data
    assert P.cobs_decode(theirs) == data


@given(st.lists(st.sampled_from([0, 1, 2, 3, 5, 0xFE, 0xFF, 7]), max_size=16).map(bytes))
@settings(max_examples=500)
def test_cobs_refuses_exactly_what_the_pypi_package_refuses(block: bytes) -> None:
    from cobs import cobs

    try:
        expected: bytes | None = cobs.decode(block)
    except cobs.DecodeError:
        expected = None
    if expected is None:
        with pytest.raises(P.FramingError):
            P.cobs_decode(block)
    else:
        assert P.cobs_decode(block) == expected


@given(frames)
def test_frame_round_trip(frame: P.Frame) -> None:
    wire = P.encode(frame)
    assert wire[-1] == 0 and 0 not in wire[:-1]
    assert P.decode_frame(wire[:-1]) == frame
    assert list(P.StreamDecoder().feed(wire)) == [frame]


@given(frames, st.data())
def test_every_single_bit_error_is_detected(frame: P.Frame, data: st.DataObject) -> None:
    wire = bytearray(P.encode(frame)[:-1])
    bit = data.draw(st.integers(0, 8 * len(wire) - 1))
    wire[bit // 8] ^= 1 << (bit % 8)
    if 0 in wire:
        # The flip made a delimiter: the stream splits into two blocks, neither of them valid.
        decoded = list(P.StreamDecoder().feed(bytes(wire) + b"\x00"))
        assert decoded == []
        return
    with pytest.raises(P.ProtocolError):
        P.decode_frame(wire)


def test_all_single_bit_errors_of_one_command() -> None:
    """Exhaustive for one frame: no flip of any bit yields an accepted frame."""
    wire = P.encode(P.CommandFrame(7, (1, 0, 1, 0, 1, 0), (100, 40000, 65535)))
    for bit in range(8 * len(wire)):
        bad = bytearray(wire)
        bad[bit // 8] ^= 1 << (bit % 8)
        assert list(P.StreamDecoder().feed(bytes(bad))) == [], f"bit {bit} went undetected"


@given(st.lists(st.tuples(st.binary(max_size=80), frames), min_size=1, max_size=10))
@settings(max_examples=200)
def test_garbage_between_frames_is_skipped(chunks: list[tuple[bytes, P.Frame]]) -> None:
    """Garbage, then a delimiter, then a frame: every frame comes through, in order."""
    stream = bytearray()
    for garbage, frame in chunks:
        stream += garbage + b"\x00" + P.encode(frame)
    dec = P.StreamDecoder()
    got: list[P.Frame] = []
    for i in range(0, len(stream), 7):  # arbitrary chunking of the byte stream
        got += dec.feed(stream[i:i + 7])
    want = [f for _, f in chunks]
    # Garbage can itself be a valid frame only with a matching CRC: vanishingly rare, but allowed.
    assert [f for f in got if f in want] == want


def test_garbage_without_a_delimiter_yields_no_frame() -> None:
    """Garbage with no delimiter after it merges with the next frame: that frame is lost, never
    replaced by a spurious one, and the merged block is counted once at its delimiter."""
    rng = random.Random(7)
    for _ in range(2000):
        choices: list[P.Frame] = [
            P.CommandFrame(rng.randrange(256), (1, 0, 1, 1, 0, 0), (1, 2, 3)),
            P.HelloFrame(rng.randrange(256)), P.ReadyFrame(1, (1, 0, 0), 1, 47331, 250)]
        frame = rng.choice(choices)
        garbage = bytes(rng.randrange(1, 256) for _ in range(rng.randint(1, 60)))
        dec = P.StreamDecoder()
        assert list(dec.feed(garbage)) == []  # nothing before a delimiter, nothing counted
        assert dec.counters == P.DecoderCounters()
        assert list(dec.feed(P.encode(frame))) == []
        c = dec.counters
        assert c.good_frames == 0 and c.crc_errors + c.framing_errors + c.rejected == 1
        # ...and the stream is in step again at once.
        assert list(dec.feed(P.encode(frame))) == [frame]


def test_block_limit_is_max_encoded() -> None:
    """A block of MAX_ENCODED bytes is decoded (and then fails on its size or CRC); one byte
    longer is dropped unread as one framing error."""
    assert P.MAX_ENCODED == P.MAX_FRAME + 1
    for length in (P.MAX_ENCODED, P.MAX_ENCODED + 1):
        dec = P.StreamDecoder()
        assert list(dec.feed(bytes([0xFF]) * length + b"\x00")) == []
        assert dec.counters.framing_errors + dec.counters.crc_errors == 1
        longer = "frame longer than" in dec.counters.last_error
        assert longer == (length > P.MAX_ENCODED), dec.counters.last_error


def test_truncated_frame_is_a_framing_or_crc_error() -> None:
    wire = P.encode(P.CommandFrame(1, (1,) * 6, (1, 2, 3)))
    dec = P.StreamDecoder()
    assert list(dec.feed(wire[:6] + b"\x00")) == []
    assert dec.counters.crc_errors + dec.counters.framing_errors == 1
    assert list(dec.feed(wire)) == [P.CommandFrame(1, (1,) * 6, (1, 2, 3))]


def _raw_frame(version: int, ftype: int, body: bytes) -> bytes:
    raw = struct.pack("<BBB", version, ftype, 0) + body
    return P.cobs_encode(raw + struct.pack(">H", P.crc16(raw))) + b"\x00"


V = P.PROTOCOL_VERSION


@pytest.mark.parametrize(("version", "ftype", "body", "message"), [
    (1, P.TYPE_COMMAND, bytes(7), "protocol version 1"),
    (3, P.TYPE_COMMAND, bytes(7), "protocol version 3"),
    (V, 0x55, bytes(7), "unknown frame type 0x55"),
    (V, P.TYPE_COMMAND, bytes(6), "body of 6 bytes; 7 expected"),
    (V, P.TYPE_COMMAND, b"\x40" + bytes(6), "only the low 6"),
    # A version-1 STATUS (33 bytes, no monitor readings) under version 2 is the wrong length.
    (V, P.TYPE_STATUS, bytes(33), "body of 33 bytes; 39 expected"),
    (V, P.TYPE_STATUS, bytes(33) + struct.pack("<3H", 0, 1024, 0), "monitor counts"),
])
def test_rejected_frames_say_why(version: int, ftype: int, body: bytes, message: str) -> None:
    dec = P.StreamDecoder()
    assert list(dec.feed(_raw_frame(version, ftype, body))) == []
    assert dec.counters.rejected == 1
    assert message in dec.counters.last_error


def test_status_layout_is_protocol_md() -> None:
    """PROTOCOL.md's STATUS table, byte by byte: the monitor counts follow uptime_ms."""
    frame = P.StatusFrame(7, 9, (1, 0, 0, 0, 0, 1), (1, 2, 3), P.FLAG_CLAMPED, 10, 11, 12, 13, 14,
                          0x01020304, monitor_counts=(205, 1023, 0))
    body = P.cobs_decode(P.encode(frame)[:-1])[3:-2]
    assert len(body) == 39
    assert body[:9] == bytes([9, 0b100001, 1, 0, 2, 0, 3, 0, P.FLAG_CLAMPED])
    assert struct.unpack_from("<6I", body, 9) == (10, 11, 12, 13, 14, 0x01020304)
    assert struct.unpack_from("<3H", body, 33) == (205, 1023, 0)


@pytest.mark.parametrize("bad", [(0, 0), (0, 0, 1024), (0, -1, 0), (0, 1.0, 0)])
def test_status_encoder_refuses_bad_counts(bad: tuple[int, ...]) -> None:
    with pytest.raises(ValueError, match=r"monitor_counts .*0\.\.1023 allowed"):
        P.encode(P.StatusFrame(0, 0, (0,) * 6, (0, 0, 0), 0, 0, 0, 0, 0, 0, 0, bad))


def test_oversize_block_is_one_framing_error_then_resync() -> None:
    dec = P.StreamDecoder()
    good = P.CommandFrame(3, (0,) * 6, (0, 0, 0))
    assert list(dec.feed(b"\x01" * 500 + b"\x00" + P.encode(good))) == [good]
    assert dec.counters.framing_errors == 1


@pytest.mark.parametrize(("valves_in", "signals_in"), [
    ((1, 0, 1), (0, 0, 0)),
    ((2, 0, 0, 0, 0, 0), (0, 0, 0)),
    ((0,) * 6, (0, 70000, 0)),
    ((0,) * 6, (0, -1, 0)),
    ((True, 0, 0, 0, 0, 0), (0, 0, 0)),
    ((1.0, 0, 0, 0, 0, 0), (0, 0, 0)),
    ((0,) * 6, (True, 0, 0)),
    ((0,) * 6, (0, 1.0, 0)),
])
def test_encoder_refuses_out_of_range(valves_in: tuple[int, ...],
                                      signals_in: tuple[int, ...]) -> None:
    with pytest.raises(ValueError, match="allowed"):
        P.encode(P.CommandFrame(0, valves_in, signals_in))
