"""snake_control.serial_link against the firmware in simavr, without ROS: a missing port,
READY, streaming, losing the port, reconnecting, command expiry and the safe close."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from snake_control import hardware_profile
from snake_control.protocol import StatusFrame
from snake_control.serial_link import LinkConfig, LinkEvent, LinkState, SerialLink
from tests import firmware_harness as fh
from tests.rosproc import wait_for

pytestmark = pytest.mark.firmware
_missing = fh.toolchain_missing()
if _missing:
    pytest.skip(f"firmware tests need the AVR toolchain and libsimavr: {_missing}",
                allow_module_level=True)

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


@pytest.fixture
def rec() -> Recorded:
    return Recorded()


@pytest.fixture
def link(tmp_path: Path, rec: Recorded) -> Iterator[SerialLink]:
    cfg = LinkConfig(port=str(tmp_path / "ttyUNO"), backoff_min_s=0.05, backoff_max_s=0.4)
    lk = SerialLink(cfg, on_status=rec.status, on_event=rec.event).start()
    yield lk
    lk.close()


def test_missing_port_then_plug_unplug_replug(built: tuple[Path, Path], tmp_path: Path,
                                              link: SerialLink, rec: Recorded) -> None:
    elf, harness = built
    wait_for(lambda: "open_failed" in rec.kinds(), 5.0, "an open_failed event")
    assert "ttyUNO" in rec.events[0].message and "retrying" in rec.events[0].message
    assert link.state in (LinkState.DOWN, LinkState.CONNECTING)
    pattern = (0, 1, 0, 1, 0, 1)
    link.set_command(pattern, (1000, 2000, 3000))
    with fh.FirmwareHarness(elf, harness, tmp_path / "ttyUNO") as uno:
        wait_for(lambda: link.state is LinkState.UP, 5.0, "the link up")
        assert link.ready is not None and link.ready.firmware_version == (1, 0, 0)
        uno.wait_until(lambda ev: fh.valves_now(ev, VALVES) == pattern, 5.0, "the pattern")
        wait_for(lambda: link.last_status is not None and link.last_status.valves == pattern,
                 5.0, "a status with the pattern")
        assert link.last_status is not None
        assert link.last_status.signals == (1000, 2000, 3000)
    wait_for(lambda: "lost" in rec.kinds(), 5.0, "a lost event after unplugging")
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
        uno.wait_until(lambda ev: fh.valves_now(ev, VALVES) == (0,) * 6, 5.0, "expiry")
        # The host sent the safe state; the firmware's own watchdog did not have to trip.
        wait_for(lambda: link.last_status is not None and link.last_status.valves == (0,) * 6,
                 5.0, "a safe status")
        assert link.last_status is not None and not link.last_status.watchdog_tripped
        assert link.current_command() == ((0,) * 6, (0, 0, 0))


def test_refuses_invalid_commands_before_sending(link: SerialLink) -> None:
    with pytest.raises(ValueError, match="allowed"):
        link.set_command((1, 0, 1), (0, 0, 0))
    with pytest.raises(ValueError, match=r"0\.\.65535"):
        link.set_command((0,) * 6, (0, 70000, 0))
    assert link.current_command() == ((0,) * 6, (0, 0, 0))
