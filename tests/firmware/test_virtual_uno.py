"""snake-virtual-uno (snake_control.hardware.virtual_uno): the real firmware in simavr on a pty.

Run as a process, as a user runs it: the pty path alone on the first stdout line, the protocol
on that pty, the simulated regulators behind the monitor readings, exit 0 on SIGINT and SIGTERM
with the harness gone. (The installed console script is walked in test_installed_scripts.)
"""

from __future__ import annotations

import math
import os
import signal
import stat
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from snake_control.hardware import profile as hardware_profile
from snake_control.hardware import protocol as P  # noqa: N812 - short name for a codec used everywhere
from tests.support import firmware_harness as fh
from tests.support.virtual_uno import VirtualUno

pytestmark = pytest.mark.firmware
fh.skip_without_toolchain("the virtual Uno's tests")

REPO = Path(__file__).resolve().parents[2]
PROFILE = hardware_profile.load()
#: The firmware's STATUS period when nothing changes (firmware/snake_firmware/config.h).
STATUS_PERIOD_MS = 50

@pytest.fixture
def uno(tmp_path: Path) -> Iterator[VirtualUno]:
    u = VirtualUno(tmp_path)
    yield u
    u.stop()


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_prints_the_pty_alone_first_speaks_the_protocol_and_exits_0(tmp_path: Path,
                                                                   sig: int) -> None:
    uno = VirtualUno(tmp_path)
    try:
        line = uno.first_line()
        assert line.endswith("\n") and line == line.strip() + "\n", repr(line)
        pty = line.strip()
        assert stat.S_ISCHR(os.stat(pty).st_mode), pty
        assert "firmware " in uno.stderr() and "(source tree" in uno.stderr(), uno.stderr()
        client = fh.RawClient(pty)
        try:
            ready = client.handshake(timeout=20)
            assert ready.max_signal == PROFILE.max_signal
            status = client.wait_frame(P.StatusFrame, lambda f: True, 10.0, "a STATUS")
            assert status.watchdog_tripped
            # Vented regulators: the monitors read 1 V, 0 Pa within one count.
            assert all(abs(PROFILE.monitor_pa(c)) <= PROFILE.monitor_resolution_pa
                       for c in status.monitor_counts), status
        finally:
            client.close()
    finally:
        code = uno.stop(sig)
    assert code == 0, uno.stderr()
    assert uno.out == [line], f"stdout holds only the pty line: {uno.out}"
    assert _gone(uno.harness_pid()), "the harness outlived the virtual Uno"


def test_readings_rise_with_the_lag_then_fall_when_the_supply_is_lost(tmp_path: Path) -> None:
    loss_s = 2.0
    uno = VirtualUno(tmp_path, "--supply-loss-at", str(loss_s))
    try:
        client = fh.RawClient(uno.first_line().strip())
        stop = threading.Event()
        try:
            client.handshake(timeout=20)
            signals = (PROFILE.to_signal(500e3),) * 3

            def stream() -> None:
                seq = 0
                while not stop.is_set():
                    seq = seq % 255 + 1
                    client.write(P.encode(P.CommandFrame(seq, (1,) * 6, signals)))
                    stop.wait(0.02)

            threading.Thread(target=stream, daemon=True).start()

            def reads(f: P.StatusFrame, low: float, high: float) -> bool:
                return (f.signals == signals and not f.flags
                        and all(low <= PROFILE.monitor_pa(c) <= high for c in f.monitor_counts))

            first = client.wait_frame(P.StatusFrame, lambda f: reads(f, -1e9, 1e9), 10.0,
                                      "the command applied")
            up = client.wait_frame(P.StatusFrame, lambda f: reads(f, 450e3, 550e3), 10.0,
                                   "0.5 MPa read back")
            down = client.wait_frame(P.StatusFrame, lambda f: reads(f, -1e9, 20e3)
                                     and f.uptime_ms > up.uptime_ms,
                                     20.0, "the readings falling after the supply loss")
        finally:
            stop.set()
            client.close()
    finally:
        code = uno.stop(signal.SIGINT)
    assert code == 0, uno.stderr()
    # Not instantly: a first-order lag of tau = 0.15 s reaches 90 % of its step after
    # tau ln 10 = 0.345 s; `first` is the first STATUS after the command (one 50 ms period at
    # most after it), so at least 0.345 - 0.05 s lie between the two readings (a regulator
    # of half the lag would show 0.17 s)...
    rise_ms = 1000 * PROFILE.time_constant_s * math.log(10) - STATUS_PERIOD_MS
    assert up.uptime_ms - first.uptime_ms >= rise_ms, (first, up)
    # ...and the readings fell only after the supply was lost, while 0.5 MPa was still commanded.
    assert up.uptime_ms < 1000 * loss_s <= down.uptime_ms, (up, down)
    assert "supply lost at 2 s" in uno.stderr()


def test_itv2010_profile_runs_the_itv2010_build(tmp_path: Path) -> None:
    """The firmware whose clamp matches the profile: the bridge would refuse any other."""
    profile = REPO / "config" / "hardware_itv2010.yaml"
    uno = VirtualUno(tmp_path, "--profile", str(profile))
    try:
        client = fh.RawClient(uno.first_line().strip())
        try:
            ready = client.handshake(timeout=20)
        finally:
            client.close()
    finally:
        assert uno.stop() == 0, uno.stderr()
    assert ready.max_signal == hardware_profile.load(profile).max_signal == 65535
    assert "build-itv2010" in uno.stderr(), uno.stderr()


@pytest.mark.parametrize(("args", "message"), [
    (("--supply-loss-at", "-1"), "argument --supply-loss-at: '-1': allowed seconds from 0 to 1e6"),
    (("--supply-loss-at", "soon"), "'soon': allowed seconds from 0 to 1e6"),
    (("--profile", "/nonexistent/p.yaml"),
     "snake-virtual-uno: hardware profile /nonexistent/p.yaml: cannot read"),
    (("--firmware", "/nonexistent/fw.elf"),
     "snake-virtual-uno: firmware /nonexistent/fw.elf does not exist; pass another with"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, args: tuple[str, ...],
                                          message: str) -> None:
    uno = VirtualUno(tmp_path, *args)
    code = uno.proc.wait(60)
    uno.stop()
    assert code == 2, uno.stderr()
    assert uno.out == [], "nothing on stdout: no pty path for a caller to mistake"
    assert message in uno.stderr(), uno.stderr()
    assert len([line for line in uno.stderr().splitlines() if "error" in line
                or "snake-virtual-uno:" in line]) == 1, uno.stderr()
