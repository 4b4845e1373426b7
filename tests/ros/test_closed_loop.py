"""The gait driving the simulation node in sim time, against the offline valve-drive run."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from snake_msgs_py.contract import TOPIC_ODOM, TOPIC_PRESSURE_SETPOINTS, TOPIC_VALVE_STATES
from snake_sim.params import RobotParams, load_params
from snake_sim.simulate import Result, run_valves
from tests.support import rosproc

pytestmark = pytest.mark.ros

DURATION_S = 20.0
PRESSURE_MPA = 0.55
#: Simulated seconds per wall second in these tests. In lockstep (the sim holds its clock at
#: each edge the gait announces until the gait has answered) the factor and the machine's load
#: cannot move the result; without it the commands arrive one wall latency late (docs/testing.md
#: gives the offset at 5x, 10x and 20x).
RTF = 20.0
#: How far the closed loop may be from the offline run, the whole way, as a fraction of the
#: distance travelled (the stamps are exact in lockstep; the rest is the offline samples' 10 ms).
PATH_TOLERANCE = 0.001
#: The offline run's gait, passed to the node explicitly (not left to the node's defaults).
ROBOT = RobotParams()
#: The robot under the axial model (docs/model.md), as a parameter file the node is given.
AXIAL_PARAMS = str(Path(__file__).resolve().parents[2] / "config" / "robot_axial.yaml")


@dataclass(frozen=True)
class Start:
    """The gait's anchor (s, sim time) and the resets before it: the robot is at rest up to
    the first reset (nothing has driven it yet) and from the last reset to the anchor. In
    between, a start that missed its reset (the gait's clock behind) drove it, rightly."""

    anchor: float
    first_reset: float
    last_reset: float

    def since_reset(self, t: np.ndarray) -> np.ndarray:
        """Which of the odometry stamps `t` (in arrival order) are the last reset's own state
        or later: the newest one stamped at the reset or before it. The clock stood at the
        reset's time before it too (held), so the state published there before the reset,
        the robot as the missed start left it, carries the same stamp."""
        since = np.zeros(len(t), dtype=bool)
        since[np.flatnonzero(t <= self.last_reset + 5e-10)[-1]:] = True
        return since


def start_closed_loop(procs: rosproc.ProcessGroup, probe: rosproc.Probe,
                      *gait_args: str, lockstep: bool = True, rtf: float = RTF,
                      sim_args: tuple[str, ...] = ()) -> Start:
    """Sim (the clock) and a stopped gait, both discovered; start the gait (in lockstep at a
    reset); its anchor and the resets. Without lockstep there is no reset: the anchor is all.

    The gait runs the offline run's period and shift (RobotParams), passed explicitly.
    """
    from builtin_interfaces.msg import Time
    from nav_msgs.msg import Odometry
    from std_srvs.srv import SetBool, Trigger

    from snake_msgs_py.contract import TOPIC_GAIT_STARTED_AT, TOPIC_SIM_RESET_AT
    from snake_msgs_py.messages import LATCHED_QOS, SERVICE_GAIT_ENABLE, STATE_QOS

    procs.executable("sim", "-p", "use_sim_time:=true", "-p", f"real_time_factor:={rtf}",
                     "-p", f"lockstep:={str(lockstep).lower()}", "-p", "state_rate_hz:=200",
                     *sim_args)
    shift = round(ROBOT.shift_percent)
    assert shift == ROBOT.shift_percent, "the gait's shift_percent is an integer parameter"
    procs.executable("gait", "-p", "use_sim_time:=true", "-p", "autostart:=false",
                     "-p", f"pressure:={PRESSURE_MPA}", "-p", f"period:={float(ROBOT.period)}",
                     "-p", f"shift_percent:={shift}", *gait_args)
    probe.odom = probe.record(TOPIC_ODOM, Odometry, STATE_QOS)  # type: ignore[attr-defined]
    started_at = probe.record(TOPIC_GAIT_STARTED_AT, Time, LATCHED_QOS)
    reset_at = probe.record(TOPIC_SIM_RESET_AT, Time, LATCHED_QOS)
    probe.wait_for_node_subscribed("/clock", "/gait")  # the gait follows the sim's /clock
    probe.wait_for_subscribers(TOPIC_VALVE_STATES, 1)
    probe.wait_for_subscribers(TOPIC_PRESSURE_SETPOINTS, 1)
    probe.wait_for_publishers(TOPIC_VALVE_STATES, 1)
    # a first start may compile the model (numba; the axial one took over 15 s, loaded)
    probe.wait_for_messages(probe.odom, 1, 120)  # type: ignore[attr-defined]
    # the sim is discovered (it subscribes to the commands): it is the clock, not a follower
    assert "/sim" not in probe.subscriber_nodes("/clock"), "the sim follows its own /clock"
    answers = []

    def started() -> bool:  # refused (success false) until the gait has received /clock
        answers.append(probe.call(SERVICE_GAIT_ENABLE, SetBool, SetBool.Request(data=True)))
        return bool(answers[-1].success)

    def start() -> float:  # the anchor is the answer on gait/started_at
        seen = len(started_at)
        rosproc.wait_for(started, 30, "the gait to start on the sim's clock", poll_s=0.05)
        return rosproc.answer_s(started_at, seen)

    if not lockstep:
        anchor = start()
        return Start(anchor, anchor, anchor)
    resets: list[float] = []

    def reset() -> float:  # refused while the stopped gait's last command is still fresh
        seen = len(reset_at)
        rosproc.wait_for(lambda: probe.call("sim/reset", Trigger, Trigger.Request()).success,
                         30, "the sim to accept a reset", poll_s=0.05)
        resets.append(rosproc.answer_s(reset_at, seen))
        return resets[-1]

    # lockstep: the sim's clock waits at a reset for the gait's start, which is anchored at
    # the reset unless the gait's clock (a /clock behind) is not there yet: then stop, again
    for _ in range(5):
        reset_s = reset()
        anchor = start()
        if abs(anchor - reset_s) <= 1e-6:
            return Start(anchor, resets[0], reset_s)
        assert probe.call(SERVICE_GAIT_ENABLE, SetBool, SetBool.Request(data=False)).success
    raise AssertionError(f"the gait never started at the reset: reset at {reset_s} s, "
                         f"started at {anchor} s")


def odom_track(rec: rosproc.Recorder) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (s) and centre-of-mass positions (n, 2) from recorded odometry."""
    msgs = rec.messages()
    t = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in msgs])
    xy = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in msgs])
    return t, xy


def wait_for_odometry(rec: rosproc.Recorder, until_s: float, stall_s: float = 30.0) -> None:
    """Until the odometry's stamps reach `until_s`, however slowly a loaded machine runs the
    loop (lockstep waits a round trip at every edge); TimeoutError once they have not advanced
    for `stall_s` wall seconds, a loop that has stopped."""
    newest = [-math.inf, time.monotonic()]

    def reached() -> bool:
        last = rec.last()
        t = -math.inf if last is None else last.header.stamp.sec + 1e-9 * last.header.stamp.nanosec
        if t > newest[0]:
            newest[:] = [t, time.monotonic()]
        if time.monotonic() - newest[1] > stall_s:
            raise TimeoutError(f"odometry stopped at t = {newest[0]:g} s for {stall_s:g} s, "
                               f"short of t = {until_s:g} s")
        return t >= until_s

    rosproc.wait_for(reached, math.inf, f"odometry up to t = {until_s:g} s")


def closed_loop_against_offline(procs: rosproc.ProcessGroup, probe: rosproc.Probe,
                                gait_args: tuple[str, ...], expected: Result,
                                sim_args: tuple[str, ...] = (),
                                min_travel_m: float = 0.05) -> tuple[np.ndarray, float]:
    """Run the closed loop for DURATION_S from the gait's start; the centre of mass's distance
    from the offline run `expected` at every odometry stamp, and the offline distance
    travelled."""
    started = start_closed_loop(procs, probe, *gait_args, sim_args=sim_args)
    anchor = started.anchor
    rec = probe.odom  # type: ignore[attr-defined]
    end = anchor + DURATION_S
    wait_for_odometry(rec, end + 0.1)
    t, xy = odom_track(rec)
    since_reset = started.since_reset(t)
    # before the first reset (at least the odometry waited for) and from the last reset on
    at_rest = xy[(t <= started.first_reset) | (since_reset & (t <= anchor))]
    assert len(at_rest) and np.allclose(at_rest, at_rest[0]), "the robot moved before the gait"
    com_offline = expected.com - expected.com[0]
    # the offline run (sampled every 10 ms) at the closed loop's own odometry stamps: the
    # sparser of the two is not interpolated
    during = since_reset & (t >= anchor) & (t <= anchor + DURATION_S + 1e-5)
    com_loop = xy[during] - at_rest[0]
    com_offline_then = np.column_stack([np.interp(t[during] - anchor, expected.t,
                                                  com_offline[:, i]) for i in (0, 1)])
    scale = float(np.linalg.norm(com_offline[-1]))
    assert scale > min_travel_m, f"the offline run hardly moves ({scale:.3f} m): nothing to compare"
    assert len(com_loop) >= DURATION_S, f"{len(com_loop)} odometry messages in {DURATION_S} s"
    # the whole way, at every stamp received (a loaded reader loses some, even a second's
    # worth: the writer keeps the last 10)
    errors = np.linalg.norm(com_loop - com_offline_then, axis=1)
    # and in the direction the offline run says: head first forward, tail first reverse
    heading = expected.link_positions[0, -1] - expected.link_positions[0, 0]
    assert np.sign(com_loop[-1] @ heading) == np.sign(com_offline[-1] @ heading)
    return errors, scale


@pytest.mark.parametrize("direction,offline", [("forward", "forward"),
                                               ("reverse", "reverse-signals")])
def test_gait_and_sim_move_as_the_offline_run(procs, probe, direction, offline) -> None:
    expected = run_valves(PRESSURE_MPA, DURATION_S, offline)
    errors, scale = closed_loop_against_offline(procs, probe, ("-p", f"direction:={direction}"),
                                                expected)
    print(f"{direction}: worst {errors.max() / scale:.2e}, end {errors[-1] / scale:.2e} "
          f"of {scale:.4f} m over {len(errors)} stamps")
    assert errors.max() <= PATH_TOLERANCE * scale, (errors.max(), scale)


@pytest.mark.slow
def test_peristalsis_moves_the_axial_robot_through_the_gait(procs, probe) -> None:
    """robot_params naming an axial parameter file, the gait in mode:=peristaltic, in lockstep:
    the three-segment robot moves head first, as the offline run of the same model does."""
    params = load_params(AXIAL_PARAMS)
    assert params.model == "axial"
    expected = run_valves(PRESSURE_MPA, DURATION_S, "forward", params, mode="peristaltic")
    errors, scale = closed_loop_against_offline(
        procs, probe, ("-p", "mode:=peristaltic"), expected,
        sim_args=("-p", f"robot_params:={AXIAL_PARAMS}"), min_travel_m=0.02)
    print(f"peristaltic: worst {errors.max() / scale:.2e} of {scale:.4f} m")
    assert expected.speed_m_s > 0
    assert errors.max() <= PATH_TOLERANCE * scale, (errors.max(), scale)


def test_sigkill_of_the_gait_vents_within_the_watchdog_in_sim_time(procs, probe) -> None:
    """The gait dies without a word: the sim's watchdog vents 0.5 s of sim time after the last
    command, measured in the sim's own time (its log), so a slow machine cannot fail it."""
    import os
    import signal

    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray, UInt8MultiArray

    from snake_msgs_py.contract import (
        TOPIC_APPLIED_PRESSURES,
        TOPIC_APPLIED_VALVES,
        TOPIC_DIAGNOSTICS,
    )
    from snake_msgs_py.messages import CLOCK_QOS, COMMAND_QOS, DIAGNOSTICS_QOS
    from tests.support.sim_watchdog import LOG_RESOLUTION_S, VENT_LOG, max_tick_s

    clock = probe.record("/clock", Clock, CLOCK_QOS)
    applied = probe.record(TOPIC_APPLIED_VALVES, UInt8MultiArray, COMMAND_QOS)
    diag = probe.record(TOPIC_DIAGNOSTICS, DiagnosticArray, DIAGNOSTICS_QOS)
    applied_pressures = probe.record(TOPIC_APPLIED_PRESSURES, Float64MultiArray, COMMAND_QOS)

    def now() -> float:
        last = clock.last()
        return -1.0 if last is None else last.clock.sec + 1e-9 * last.clock.nanosec

    anchor = start_closed_loop(procs, probe, lockstep=False, rtf=2.0).anchor
    rosproc.wait_for(lambda: now() >= anchor + 1.0 and any(bytes(applied.last().data)), 60,
                     "the gait driving the sim")
    sim = next(p for p in procs.procs if p.label == "sim")
    gait = next(p for p in procs.procs if p.label == "gait")
    trips_before = len(VENT_LOG.findall(sim.stderr()))
    os.kill(gait.pid, signal.SIGKILL)
    assert gait.wait(30) == -signal.SIGKILL
    rosproc.wait_for(lambda: not any(bytes(applied.last().data)), 30,
                     "every applied valve vented")
    rosproc.wait_for(lambda: len(VENT_LOG.findall(sim.stderr())) > trips_before, 30,
                     "the sim's watchdog to log the vent")
    vented, last = map(float, VENT_LOG.findall(sim.stderr())[-1])
    # 0.5 s after the last command, checked once a tick (at most max_tick_s of sim time)
    assert 0.5 - LOG_RESOLUTION_S <= vented - last <= 0.5 + max_tick_s(2.0) + LOG_RESOLUTION_S, \
        (last, vented)
    assert vented >= anchor + 1.0, (anchor, vented)  # this trip, not one before the gait ran
    rosproc.wait_for(lambda: max(applied_pressures.last().data) < 1e3, 10, "setpoints at zero")

    def tripped() -> bool:
        last = diag.last()
        return last is not None and {kv.key: kv.value for kv in last.status[0].values}.get(
            "watchdog", "").startswith("tripped")

    rosproc.wait_for(tripped, 10, "/diagnostics to show the watchdog tripped")
    assert not any(bytes(applied.last().data))
