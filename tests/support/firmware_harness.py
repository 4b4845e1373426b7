"""Python driver of firmware/harness/fil_harness.c: builds it and the firmware, runs them, and
collects the pin, duty, delimiter, hold and simulated-regulator pressure reports with their
simulated timestamps.

Used by the firmware-in-the-loop tests and the latency benchmark. No ROS.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

import pytest

from snake_control.hardware import virtual_uno

if TYPE_CHECKING:
    from snake_control.hardware.profile import HardwareProfile
    from snake_control.hardware.protocol import ReadyFrame

#: A frame type of snake_control.hardware.protocol, for RawClient.wait_frame.
F = TypeVar("F")

REPO = Path(__file__).resolve().parents[2]
FIRMWARE_DIR = REPO / "firmware"
BUILD = FIRMWARE_DIR / "build"
ELF = BUILD / "snake_firmware.elf"
HARNESS = BUILD / "fil_harness"


def skip_without_toolchain(who: str = "firmware tests") -> None:
    """Skip the calling module (or test) where the firmware cannot be built and run; with CI
    set, tests/conftest.py reports that skip as a failure naming the reason."""
    missing = toolchain_missing()
    if missing is not None:
        pytest.skip(f"{who} need the AVR toolchain and libsimavr: {missing}",
                    allow_module_level=True)


def toolchain_missing() -> str | None:
    """Why the firmware tests cannot run here, or None if they can."""
    for tool in ("avr-gcc", "avr-g++", "avr-size", "make", "gcc"):
        if shutil.which(tool) is None:
            return f"{tool} not found (apt-get install gcc-avr avr-libc binutils-avr make gcc)"
    for header in ("/usr/include/simavr/sim_avr.h", "/usr/include/simavr/parts/uart_pty.h"):
        if not os.path.exists(header):
            return f"{header} not found (apt-get install libsimavr-dev libelf-dev)"
    if not os.path.isdir("/usr/share/arduino/hardware/arduino/avr/cores/arduino"):
        return "Arduino AVR core not found (apt-get install arduino-core-avr)"
    return None


_build_lock = threading.Lock()


def build(regulator: str = "itv2050", test_hooks: bool = False) -> tuple[Path, Path]:
    """Build the firmware and the harness with make; returns (elf, harness).

    test_hooks: the simulation-only build whose loop hangs on frame type 0x7E (watchdog test).
    """
    with _build_lock, virtual_uno.make_lock():  # threads here, other test workers, other runs
        args = ["make", "-s", "-C", str(FIRMWARE_DIR), f"REGULATOR={regulator}",
                f"TEST_HOOKS={int(test_hooks)}", "all", "harness"]
        out = subprocess.run(args, capture_output=True, text=True)
        if out.returncode != 0:
            raise RuntimeError(f"{' '.join(args)} failed:\n{out.stdout}\n{out.stderr}")
    name = "build" if regulator == "itv2050" else f"build-{regulator}"
    build_dir = FIRMWARE_DIR / (name + ("-test" if test_hooks else ""))
    return build_dir / "snake_firmware.elf", build_dir / "fil_harness"


@dataclass(frozen=True)
class Event:
    """One report at simulated time t_ns. kind: "pin" and "duty" (pin, value), "delim",
    "reset", "hold", "wall" (value: CLOCK_MONOTONIC ns), "pressure" (pin: regulator index
    0..2, value: delivered pressure, Pa)."""

    t_ns: int
    kind: str
    pin: int = -1
    value: int = 0


@dataclass
class FirmwareHarness:
    """One running simulated Uno. Start with `start()`, end with `stop()` (or use as context)."""

    elf: Path
    harness: Path
    link: Path
    realtime: bool = True
    #: Hold simulated time while the host is silent (fil_harness.c --host-paced): for tests
    #: whose host is a thread of the loaded test process and whose subject is not the watchdog.
    host_paced: bool = False
    wall: bool = False
    #: The simulated regulators (fil_harness.c): time constant, full scale, monitor range, and the
    #: simulated second from which the air supply is lost (None: never).
    tau_s: float | None = None
    full_scale_pa: float | None = None
    monitor_v: tuple[float, float] | None = None
    supply_loss_at_s: float | None = None
    events: list[Event] = field(default_factory=list)
    pty: str = ""
    _proc: subprocess.Popen[str] | None = None
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _cond: threading.Condition = field(init=False)
    _reader: threading.Thread | None = None
    exit_line: str = ""

    def __post_init__(self) -> None:
        self._cond = threading.Condition(self._lock)

    def start(self, timeout: float = 10.0) -> FirmwareHarness:
        args = [str(self.harness), str(self.elf), "--link", str(self.link)]
        if self.realtime:
            args.append("--realtime")
        if self.host_paced:
            args.append("--host-paced")
        if self.wall:
            args.append("--wall")
        if self.tau_s is not None:
            args += ["--tau", repr(self.tau_s)]
        if self.full_scale_pa is not None:
            args += ["--full-scale-pa", repr(self.full_scale_pa)]
        if self.monitor_v is not None:
            args += ["--monitor-v", f"{self.monitor_v[0]!r},{self.monitor_v[1]!r}"]
        if self.supply_loss_at_s is not None:
            args += ["--supply-loss-at", repr(self.supply_loss_at_s)]
        self._proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                      text=True, bufsize=1)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        with self._cond:
            if not self._cond.wait_for(lambda: bool(self.pty) or self.exit_line, timeout):
                raise TimeoutError("harness printed no pty line")
        if not self.pty:
            raise RuntimeError(f"harness ended: {self.exit_line}")
        return self

    def _read(self) -> None:
        assert self._proc is not None and self._proc.stdout is not None
        for line in self._proc.stdout:
            parts = line.split()
            with self._cond:
                if len(parts) == 2 and parts[0] == "pty":
                    self.pty = parts[1]
                elif parts and parts[0] == "exit":
                    self.exit_line = line.strip()
                elif len(parts) >= 4 and len(parts) % 2 == 0 and parts[1] in ("pin", "duty"):
                    # All pins of one line changed at the same simulated instant.
                    self.events += [Event(int(parts[0]), parts[1], int(parts[i]),
                                          int(parts[i + 1])) for i in range(2, len(parts), 2)]
                elif len(parts) == 5 and parts[1] == "pressure":
                    self.events += [Event(int(parts[0]), "pressure", i, int(parts[2 + i]))
                                    for i in range(3)]
                elif len(parts) == 3 and parts[1] == "wall":
                    self.events.append(Event(int(parts[0]), "wall", value=int(parts[2])))
                elif len(parts) == 2 and parts[1] in ("delim", "reset", "hold"):
                    self.events.append(Event(int(parts[0]), parts[1]))
                else:
                    continue
                self._cond.notify_all()
        with self._cond:
            self.exit_line = self.exit_line or "eof"
            self._cond.notify_all()

    @property
    def pid(self) -> int:
        assert self._proc is not None
        return self._proc.pid

    def stop(self) -> int:
        """SIGTERM the harness (it removes its link) and wait; returns its exit code."""
        if self._proc is None:
            return 0
        if self._proc.poll() is None:
            self._proc.send_signal(signal.SIGTERM)
            try:
                self._proc.wait(10)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        if self._reader is not None:
            self._reader.join(5)
        return int(self._proc.returncode)

    def __enter__(self) -> FirmwareHarness:
        return self.start() if self._proc is None else self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def snapshot(self) -> list[Event]:
        with self._lock:
            return list(self.events)

    def wait_until(self, predicate: Callable[[list[Event]], bool], timeout: float,
                   what: str) -> list[Event]:
        """Wait (a bound for failure, not a measured time) until predicate(events) holds."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while not predicate(self.events):
                left = deadline - time.monotonic()
                if left <= 0 or self.exit_line:
                    raise AssertionError(f"timed out after {timeout} s waiting for {what}; "
                                         f"last events {self.events[-8:]}; {self.exit_line}")
                self._cond.wait(min(left, 0.2))
            return list(self.events)


def valve_timeline(events: Sequence[Event],
                   valve_pins: Sequence[int]) -> list[tuple[int, tuple[int, ...]]]:
    """(t_ns, six valve levels) after each simulated instant at which any valve pin changed."""
    index = {pin: k for k, pin in enumerate(valve_pins)}
    state = [0] * len(valve_pins)
    out: list[tuple[int, tuple[int, ...]]] = []
    for ev in events:
        if ev.kind != "pin" or ev.pin not in index:
            continue
        state[index[ev.pin]] = ev.value
        if out and out[-1][0] == ev.t_ns:
            out[-1] = (ev.t_ns, tuple(state))
        else:
            out.append((ev.t_ns, tuple(state)))
    return out


def valves_now(events: Sequence[Event], valve_pins: Sequence[int]) -> tuple[int, ...]:
    line = valve_timeline(events, valve_pins)
    return line[-1][1] if line else (0,) * len(valve_pins)


def duty_now(events: Sequence[Event], pin: int) -> int:
    for ev in reversed(events):
        if ev.kind == "duty" and ev.pin == pin:
            return ev.value
    return 0


def pressure_range(events: Sequence[Event], regulator: int, t0_ns: int,
                   t1_ns: int) -> tuple[int, int]:
    """(lowest, highest) delivered pressure of `regulator` in [t0_ns, t1_ns] (Pa): the value
    reported last before t0 and every one reported inside the interval."""
    before, inside = 0, []
    for ev in events:
        if ev.kind != "pressure" or ev.pin != regulator:
            continue
        if ev.t_ns <= t0_ns:
            before = ev.value
        elif ev.t_ns <= t1_ns:
            inside.append(ev.value)
    values = [before, *inside]
    return min(values), max(values)


def delivered_pa(profile: HardwareProfile, setpoint_pa: float) -> float:
    """Where a simulated regulator settles for `setpoint_pa`: the 8-bit PWM duty's share of
    10 V, through the regulator's 0-10 V = 0..full scale."""
    from snake_control.hardware import protocol

    return protocol.duty_of_signal(profile.to_signal(setpoint_pa)) / 255 * profile.full_scale_pa


def settled_reading_pa(profile: HardwareProfile, setpoint_pa: float) -> float:
    """The measured pressure the bridge reports for a regulator settled at `setpoint_pa`: the
    ADC count of its monitor output (one count is about 1.1 kPa), 0 when vented."""
    return max(0.0, profile.monitor_pa(profile.monitor_count(delivered_pa(profile, setpoint_pa))))


def pressure_now(events: Sequence[Event], regulator: int) -> int:
    for ev in reversed(events):
        if ev.kind == "pressure" and ev.pin == regulator:
            return ev.value
    return 0


class RawClient:
    """A plain pyserial client of the firmware, for tests that need byte-exact control."""

    def __init__(self, port: str | Path, baud: int = 115200) -> None:
        import serial

        from snake_control.hardware import protocol

        self.port = serial.Serial(str(port), baud, timeout=0.05)
        self.decoder = protocol.StreamDecoder()
        self.frames: list[object] = []
        self.sent = bytearray()
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.port.read(4096)
            except Exception:  # port closed under us: the test decides what that means
                return
            if data:
                frames = list(self.decoder.feed(data))
                with self._cond:
                    self.frames += frames
                    self._cond.notify_all()

    def write(self, data: bytes) -> None:
        self.sent += data
        self.port.write(data)

    def wait_frame(self, kind: type[F], predicate: Callable[[F], bool], timeout: float,
                   what: str) -> F:
        """The first frame of `kind` (P.StatusFrame, P.ReadyFrame) that `predicate` accepts,
        typed as that kind; AssertionError naming `what` after `timeout` s."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                for frame in self.frames:
                    if isinstance(frame, kind) and predicate(frame):
                        return frame
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"timed out after {timeout} s waiting for {what}")
                self._cond.wait(min(left, 0.2))

    def handshake(self, timeout: float = 5.0) -> ReadyFrame:
        """HELLO until READY."""
        from snake_control.hardware import protocol as P  # noqa: N812 - the tests' name

        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.write(P.encode(P.HelloFrame(0)))
            try:
                return self.wait_frame(P.ReadyFrame, lambda f: True, 0.25, "READY")
            except AssertionError:
                continue
        raise AssertionError(f"no READY within {timeout} s")

    def handshake_counting_hellos(self, timeout: float = 10.0) -> int:
        """HELLO until READY, then until a STATUS whose good-frame count is every HELLO sent
        (the firmware counts each, also those before its READY): that count, so a test's
        later counts are exact."""
        from snake_control.hardware import protocol as P  # noqa: N812 - the tests' name

        self.handshake()
        hellos = self.sent.count(P.encode(P.HelloFrame(0)))
        self.wait_frame(P.StatusFrame, lambda f: f.good_frames == hellos, timeout,
                        f"a status counting the {hellos} HELLOs")
        return hellos

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.port.close()
