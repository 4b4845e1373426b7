"""The gait driving the simulation node in sim time, against the offline valve-drive run."""

from __future__ import annotations

import re

import numpy as np
import pytest

from snake_msgs_py.contract import TOPIC_ODOM, TOPIC_PRESSURE_SETPOINTS, TOPIC_VALVE_STATES
from snake_sim.simulate import run_valves
from tests import rosproc

pytestmark = pytest.mark.ros

DURATION_S = 20.0
PRESSURE_MPA = 0.55
#: Simulated seconds per wall second in these tests (the benchmark measures how far it goes).
RTF = 4.0


def start_closed_loop(procs: rosproc.ProcessGroup, probe: rosproc.Probe,
                      *gait_args: str) -> float:
    """Sim (the clock) and a stopped gait, both discovered; start the gait; its anchor time."""
    from nav_msgs.msg import Odometry
    from std_srvs.srv import SetBool

    from snake_msgs_py.messages import STATE_QOS

    procs.executable("sim", "-p", "use_sim_time:=true", "-p", f"real_time_factor:={RTF}")
    procs.executable("gait", "-p", "use_sim_time:=true", "-p", "autostart:=false",
                     "-p", f"pressure:={PRESSURE_MPA}", *gait_args)
    probe.odom = probe.record(TOPIC_ODOM, Odometry, STATE_QOS)  # type: ignore[attr-defined]
    probe.wait_for_subscribers("/clock", 2)          # the gait and the sim follow /clock
    probe.wait_for_subscribers(TOPIC_VALVE_STATES, 1)
    probe.wait_for_subscribers(TOPIC_PRESSURE_SETPOINTS, 1)
    probe.wait_for_publishers(TOPIC_VALVE_STATES, 1)
    probe.wait_for_messages(probe.odom, 1)  # type: ignore[attr-defined]
    res = probe.call("/gait/enable", SetBool, SetBool.Request(data=True))
    match = re.search(r"anchored at t = ([0-9.]+) s", res.message)
    assert res.success and match, res.message
    return float(match.group(1))


def odom_track(rec: rosproc.Recorder) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (s) and centre-of-mass positions (n, 2) from recorded odometry."""
    msgs = rec.messages()
    t = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in msgs])
    xy = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in msgs])
    return t, xy


@pytest.mark.parametrize("direction,offline", [("forward", "forward"),
                                               ("reverse", "reverse-signals")])
def test_gait_and_sim_move_as_the_offline_run(procs, probe, direction, offline) -> None:
    anchor = start_closed_loop(procs, probe, "-p", f"direction:={direction}")
    rec = probe.odom
    end = anchor + DURATION_S
    rosproc.wait_for(lambda: len(rec) > 0 and odom_track(rec)[0][-1] >= end + 0.1,
                     timeout=DURATION_S / RTF * 4 + 30, what=f"odometry up to t = {end:g} s")
    t, xy = odom_track(rec)
    at_rest = xy[t <= anchor]
    assert len(at_rest) and np.allclose(at_rest, at_rest[0]), "the robot moved before the gait"
    expected = run_valves(PRESSURE_MPA, DURATION_S, offline)
    com_offline = expected.com - expected.com[0]
    moved = np.interp(anchor + expected.t, t, xy[:, 0]) - at_rest[0, 0], \
        np.interp(anchor + expected.t, t, xy[:, 1]) - at_rest[0, 1]
    com_loop = np.column_stack(moved)
    scale = float(np.linalg.norm(com_offline[-1]))
    assert scale > 0.05, f"the offline run hardly moves ({scale:.3f} m): nothing to compare"
    # where it ends up, and the whole way there, within 10 % of the distance travelled
    end_error = float(np.linalg.norm(com_loop[-1] - com_offline[-1]))
    assert end_error <= 0.1 * scale, (end_error, scale, com_loop[-1], com_offline[-1])
    worst = float(np.linalg.norm(com_loop - com_offline, axis=1).max())
    assert worst <= 0.1 * scale, (worst, scale)
    # and in the direction the offline run says: head first forward, tail first reverse
    heading = expected.link_positions[0, -1] - expected.link_positions[0, 0]
    assert np.sign(com_loop[-1] @ heading) == np.sign(com_offline[-1] @ heading)
