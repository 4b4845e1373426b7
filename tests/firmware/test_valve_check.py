"""valve_check, the commissioning routine, against the virtual Uno through the real bridge:
its output, its verdicts (a lost supply fails), its safe end on Ctrl-C, and its refusal while
the gait runs.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

from snake_control.hardware import profile as hardware_profile
from snake_msgs_py.contract import TOPIC_APPLIED_VALVES
from snake_msgs_py.robot import REGULATOR_NAMES, VALVE_NAMES
from tests.support import firmware_harness as fh
from tests.support import rosproc

pytestmark = [pytest.mark.firmware, pytest.mark.ros]
fh.skip_without_toolchain("valve_check's tests")

from std_msgs.msg import UInt8MultiArray  # noqa: E402

from snake_msgs_py.messages import COMMAND_QOS  # noqa: E402

CONFIG = Path(__file__).resolve().parents[2] / "config"
PROFILE_FILE = CONFIG / "hardware_itv2050.yaml"
PROFILE = hardware_profile.load(PROFILE_FILE)
TIMEOUT_S = 120.0  # failure bounds: a first run may build the firmware; the box is loaded
#: Short steps: the routine's timing is not under test here, its order and verdicts are.
FAST = ("--valve-time", "0.3", "--print-period", "0.2", "--hardware-profile", str(PROFILE_FILE))


def _virtual_uno(procs: rosproc.ProcessGroup, *args: str) -> str:
    """Start the source tree's snake-virtual-uno; the pty path from its first line."""
    uno = procs.argv([sys.executable, "-m", "snake_control.hardware.virtual_uno",
                      "--profile", str(PROFILE_FILE), *args], label="virtual_uno")

    def printed() -> bool:
        assert uno.alive(), uno.output()
        return "\n" in uno.stdout()

    rosproc.wait_for(printed, TIMEOUT_S, "the virtual Uno's pty")
    return uno.stdout().splitlines()[0]


def _bridge(procs: rosproc.ProcessGroup, pty: str) -> rosproc.NodeProcess:
    return procs.executable("bridge", "-p", f"port:={pty}", "-p", "boot_wait_s:=0.0",
                            "-p", f"hardware_profile:={PROFILE_FILE}")


def _valve_check(procs: rosproc.ProcessGroup, *args: str) -> rosproc.NodeProcess:
    return procs.argv([*rosproc.executable_argv("valve_check"), *FAST, *args],
                      label="valve_check")


def _lines(proc: rosproc.NodeProcess, prefix: str) -> list[str]:
    return [line for line in proc.stdout().splitlines() if line.startswith(prefix)]


@pytest.mark.slow
def test_valve_check_opens_each_valve_then_passes_each_regulator(procs, probe) -> None:
    applied = probe.record(TOPIC_APPLIED_VALVES, UInt8MultiArray, COMMAND_QOS)
    pty = _virtual_uno(procs)
    _bridge(procs, pty)
    # 3 s per regulator, not the default settling time + 1 s (1.6 s): a loaded machine runs the
    # simulated regulators late (in a parallel fresh-clone run at load average 7-10 one read
    # 0.268 MPa after 1.6 s, the one before still 0.030), and only the verdicts are under test
    check = _valve_check(procs, "--regulator-time", "3.0")
    assert check.wait(3 * TIMEOUT_S) == 0, check.output()
    out = check.stdout()
    # each valve alone, in the contract's order, applied by the firmware as commanded
    valves = _lines(check, "valve ")
    assert [line.split()[2].rstrip(":") for line in valves] == list(VALVE_NAMES), out
    applied_lines = _lines(check, "  applied valves")
    for k, line in enumerate(applied_lines):
        bits = "".join("1" if j == k else "0" for j in range(6))
        assert line.startswith(f"  applied valves {bits} (commanded {bits}): ok"), line
    assert len(applied_lines) == 6, out
    # each regulator stepped alone: readings printed while it rises, then PASS by name
    verdicts = _lines(check, "PASS ") + _lines(check, "FAIL ")
    assert [v.split()[1].rstrip(":") for v in verdicts] == list(REGULATOR_NAMES), out
    # PASS allows +-0.03 MPa (valve_check's tolerance), so that alone could not fail here. The
    # simulated regulator lags, never overshoots: a reading above its settled ADC count (two
    # counts and the print's rounding allowed) is a wrong conversion, one below is a regulator
    # not settled yet (a loaded machine runs the simulation late), which PASS bounds.
    top_mpa = (fh.settled_reading_pa(PROFILE, 0.3e6) + 2 * PROFILE.monitor_resolution_pa) / 1e6
    for i, verdict in enumerate(verdicts):
        m = re.match(rf"PASS {REGULATOR_NAMES[i]}: reads (0\.\d+) MPa for 0\.300 MPa", verdict)
        assert m, verdict
        assert 0.27 <= float(m.group(1)) <= top_mpa + 0.0005, (verdict, top_mpa)
    readings = [float(x) for x in re.findall(r"measured tail (\d\.\d+)", out)]
    assert readings and min(readings) < 0.29 <= max(readings), out  # the tail rising
    assert "sent the safe state" in out
    assert out.strip().endswith("valve_check: PASS: 3 of 3 regulators passed, 6 of 6 valves "
                                "applied"), out
    # what the bridge applied ends safe
    rosproc.wait_for(lambda: applied.last() is not None and not any(applied.last().data), 10,
                     "the bridge's applied valves back to all vented")


@pytest.mark.slow
def test_a_lost_supply_fails_every_regulator(procs, probe) -> None:
    pty = _virtual_uno(procs, "--supply-loss-at", "0")
    _bridge(procs, pty)
    check = _valve_check(procs)
    assert check.wait(3 * TIMEOUT_S) == 1, check.output()
    fails = _lines(check, "FAIL ")
    assert [f.split()[1].rstrip(":") for f in fails] == list(REGULATOR_NAMES), check.output()
    assert all("its monitor reads 0.000 MPa for 0.300 MPa" in f for f in fails), fails
    assert "valve_check: FAIL: 0 of 3 regulators passed" in check.stdout()


@pytest.mark.slow
def test_ctrl_c_leaves_the_robot_safe(procs, probe) -> None:
    applied = probe.record(TOPIC_APPLIED_VALVES, UInt8MultiArray, COMMAND_QOS)
    pty = _virtual_uno(procs)
    _bridge(procs, pty)
    check = procs.argv([*rosproc.executable_argv("valve_check"), "--valve-time", "5",
                        "--hardware-profile", str(PROFILE_FILE)], label="valve_check")
    rosproc.wait_for(lambda: bool(_lines(check, "valve 2/6")), TIMEOUT_S, "the second valve")
    rosproc.wait_for(lambda: applied.last() is not None
                     and tuple(applied.last().data) == (0, 1, 0, 0, 0, 0), TIMEOUT_S,
                     "the second valve applied")
    check.interrupt()
    assert check.wait(TIMEOUT_S) == 130, check.output()
    assert "sent the safe state (every valve vented, every setpoint 0)" in check.stdout()
    assert "did not confirm" not in check.stdout(), check.output()
    assert not any(applied.last().data)


@pytest.mark.slow
def test_refuses_while_the_gait_publishes(procs, probe) -> None:
    applied = probe.record(TOPIC_APPLIED_VALVES, UInt8MultiArray, COMMAND_QOS)
    pty = _virtual_uno(procs)
    _bridge(procs, pty)
    probe.wait_for_subscribers("valve_states", timeout=TIMEOUT_S)
    gait = procs.executable("gait", "-p", "pressure:=0.55", "-p", "period:=1.0")
    rosproc.wait_for(lambda: len({bytes(m.data) for m in applied.messages()}) >= 3, TIMEOUT_S,
                     "the gait's pattern applied by the firmware")
    check = _valve_check(procs)
    assert check.wait(TIMEOUT_S) == 2, check.output()
    err = check.stderr()
    # Either guard may see the gait first: the graph (once discovery has shown valve_check the
    # gait's publisher) or the bridge's own command age on /diagnostics. Both refuse, naming it.
    assert ("valve_check: refused: /gait publish(es) valve_states" in err
            or re.search(r"valve_check: refused: the bridge accepted a command [0-9.]+ s ago from "
                         r"another node; stop the gait", err)), check.output()
    assert _lines(check, "valve ") == [], check.output()
    # valve_check never commanded anything: no applied state had one valve alone open
    assert not any(sum(m.data) == 1 for m in applied.messages())
    assert gait.alive()


def test_refuses_in_one_line_when_no_bridge_appears(procs) -> None:
    check = _valve_check(procs, "--discovery-timeout", "1")
    assert check.wait(TIMEOUT_S) == 2, check.output()
    lines = check.stderr().strip().splitlines()
    assert lines == ["valve_check: no bridge (a node subscribing to /valve_states and "
                     "publishing /applied/pressures) appeared within 1 s"], check.output()
    assert "Traceback" not in check.output()
