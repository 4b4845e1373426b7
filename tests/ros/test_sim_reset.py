"""The simulation node's `~/reset` (std_srvs/Trigger) and its `lockstep`, against a real node."""

from __future__ import annotations

import math

import pytest

from tests.support import rosproc

pytestmark = pytest.mark.ros


def _stamp(msg) -> float:
    return float(msg.header.stamp.sec) + 1e-9 * float(msg.header.stamp.nanosec)


def test_reset_is_refused_while_driven_then_restores_the_start_state(procs, probe) -> None:
    from builtin_interfaces.msg import Time
    from nav_msgs.msg import Odometry
    from std_msgs.msg import Float64MultiArray, UInt8MultiArray
    from std_srvs.srv import Trigger

    from snake_msgs_py.contract import (
        TOPIC_PRESSURE_SETPOINTS,
        TOPIC_SIM_RESET_AT,
        TOPIC_VALVE_STATES,
    )
    from snake_msgs_py.messages import (
        COMMAND_QOS,
        LATCHED_QOS,
        STATE_QOS,
        pressures_to_msg,
        valves_to_msg,
    )

    # a long watchdog: the command stays fresh however late the probe's call comes
    procs.executable("sim", "-p", "use_sim_time:=true", "-p", "real_time_factor:=5.0",
                     "-p", "command_timeout_s:=10.0")
    odom = probe.record("odom", Odometry, STATE_QOS)
    reset_at = probe.record(TOPIC_SIM_RESET_AT, Time, LATCHED_QOS)
    valves = probe.publisher(TOPIC_VALVE_STATES, UInt8MultiArray, COMMAND_QOS)
    pressures = probe.publisher(TOPIC_PRESSURE_SETPOINTS, Float64MultiArray, COMMAND_QOS)
    probe.wait_for_matched(valves)
    probe.wait_for_matched(pressures)
    probe.wait_for_messages(odom, 1, 120)  # a first start may compile the model (numba)
    start = odom.last().pose.pose.position

    def drive(v: tuple[int, ...], p: float) -> None:
        valves.publish(valves_to_msg(v))
        pressures.publish(pressures_to_msg((p,) * 3))

    # bend it: one side of every segment open at 0.6 MPa, repeated so that it stays fresh
    def moved() -> bool:
        drive((1, 0, 1, 0, 1, 0), 0.6e6)
        pos = odom.last().pose.pose.position
        return math.hypot(pos.x - start.x, pos.y - start.y) > 0.002

    rosproc.wait_for(moved, 30, "the robot to move under a command", poll_s=0.05)
    res = probe.call("sim/reset", Trigger)
    assert not res.success and "stop the gait first" in res.message, res.message

    drive((0,) * 6, 0.0)  # the safe state: a reset is allowed, fresh or not
    answers = []

    def reset() -> bool:
        answers.append(probe.call("sim/reset", Trigger))
        return bool(answers[-1].success)

    driven_until = _stamp(odom.last())
    rosproc.wait_for(reset, 30, "the reset to be accepted", poll_s=0.05)
    # the answer as data: the refused call published nothing, so the first time on
    # sim/reset_at is this reset's
    at = rosproc.answer_s(reset_at, 0)
    # the clock ran on from where it was (no jump back); odometry before that time is the bent
    # robot, after it the start state (straight along +x, tail centroid at the origin). At the
    # time itself come both: the last step before the reset and the reset's own state.
    assert at >= driven_until
    rosproc.wait_for(lambda: _stamp(odom.last()) >= at + 0.5, 60, "odometry after the reset")
    before = [m for m in odom.messages() if _stamp(m) < at][-1].pose.pose.position
    assert math.hypot(before.x - start.x, before.y - start.y) > 1e-6
    first = next(m for m in odom.messages() if _stamp(m) > at).pose.pose.position
    assert (first.x, first.y) == pytest.approx((start.x, start.y), abs=1e-9)
    # at rest, vented, no pressure: it stays there
    after = odom.last()
    p = after.pose.pose.position
    assert (p.x, p.y) == pytest.approx((start.x, start.y), abs=1e-9)
    assert after.twist.twist.linear.x == pytest.approx(0.0, abs=1e-9)
    stamps = [_stamp(m) for m in odom.messages()]
    assert stamps == sorted(stamps)
    assert len(reset_at) == 1, [m.msg for m in reset_at.snapshot()]


def test_lockstep_needs_sim_time(procs) -> None:
    sim = procs.executable("sim", "-p", "lockstep:=true")
    assert sim.wait(60) == 2
    assert "lockstep = true refused" in sim.stderr() and "use_sim_time" in sim.stderr()
