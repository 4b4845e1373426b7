"""The simulation node in its own process: what it publishes, what it refuses, its watchdog."""

from __future__ import annotations

import math

import pytest

from snake_msgs_py.contract import (
    TOPIC_APPLIED_PRESSURES,
    TOPIC_APPLIED_VALVES,
    TOPIC_DIAGNOSTICS,
    TOPIC_JOINT_STATES,
    TOPIC_LINK_POSES,
    TOPIC_MARKERS,
    TOPIC_ODOM,
    TOPIC_PRESSURE_SETPOINTS,
    TOPIC_VALVE_STATES,
)
from snake_msgs_py.robot import JOINT_NAMES, N_LINKS
from tests.support import rosproc
from tests.support.sim_watchdog import LOG_RESOLUTION_S, VENT_LOG, max_tick_s

pytestmark = pytest.mark.ros

OPEN_LEFT = [1, 0, 1, 0, 1, 0]
GOOD_PA = [0.2e6] * 3


class SimWatch:
    """A simulation node, the probe's recorders of its outputs, and a commander."""

    def __init__(self, procs: rosproc.ProcessGroup, probe: rosproc.Probe, *args: str) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Float64MultiArray, UInt8MultiArray

        from snake_msgs_py.messages import COMMAND_QOS

        self.probe = probe
        self.applied_valves = probe.record(TOPIC_APPLIED_VALVES, UInt8MultiArray, COMMAND_QOS)
        self.applied_pa = probe.record(TOPIC_APPLIED_PRESSURES, Float64MultiArray, COMMAND_QOS)
        self.diag = probe.record(TOPIC_DIAGNOSTICS, DiagnosticArray, COMMAND_QOS)
        self.valves_pub = probe.publisher(TOPIC_VALVE_STATES, UInt8MultiArray, COMMAND_QOS)
        self.pa_pub = probe.publisher(TOPIC_PRESSURE_SETPOINTS, Float64MultiArray, COMMAND_QOS)
        self.proc = procs.executable("sim", *args)
        probe.wait_for_matched(self.valves_pub)
        probe.wait_for_matched(self.pa_pub)
        probe.wait_for_messages(self.applied_valves)

    def send(self, valves: list[int], pressures: list[float]) -> None:
        from std_msgs.msg import Float64MultiArray, UInt8MultiArray

        self.valves_pub.publish(UInt8MultiArray(data=valves))
        self.pa_pub.publish(Float64MultiArray(data=pressures))

    def diagnostics(self) -> dict[str, str]:
        last = self.diag.last()
        assert last is not None
        return {kv.key: kv.value for kv in last.status[0].values}

    def wait_diag(self, pred, what: str, timeout: float = 10.0) -> dict[str, str]:
        rosproc.wait_for(lambda: self.diag.last() is not None and pred(self.diagnostics()),
                         timeout, what)
        return self.diagnostics()


def test_publishes_state_and_diagnostics(procs, probe) -> None:
    from geometry_msgs.msg import PoseArray
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import MarkerArray

    from snake_msgs_py.messages import STATE_QOS

    recs = {name: probe.record(name, kind, STATE_QOS) for name, kind in (
        (TOPIC_ODOM, Odometry), (TOPIC_LINK_POSES, PoseArray), (TOPIC_JOINT_STATES, JointState),
        (TOPIC_MARKERS, MarkerArray))}
    sim = SimWatch(procs, probe)
    for rec in recs.values():
        probe.wait_for_messages(rec, 2)
    odom = recs[TOPIC_ODOM].last()
    assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
    assert odom.pose.pose.position.x == pytest.approx(4 * 0.036, abs=1e-6)  # straight, at rest
    assert len(recs[TOPIC_LINK_POSES].last().poses) == N_LINKS
    joints = recs[TOPIC_JOINT_STATES].last()
    assert list(joints.name) == list(JOINT_NAMES) and len(joints.position) == 8
    assert {m.ns for m in recs[TOPIC_MARKERS].last().markers} == {"links", "chambers", "path"}
    d = sim.wait_diag(lambda d: True, "diagnostics")
    status = sim.diag.last().status[0]
    assert status.hardware_id == "snake_sim" and status.name == "snake_control: actuators"
    for key in ("link", "firmware version", "status age s", "command age s",
                "commands accepted", "commands refused", "watchdog"):
        assert key in d, key
    assert d["link"] == "up" and d["firmware version"].startswith("snake_sim")
    # every parameter is read at start only, use_sim_time included
    for name, value in (("use_sim_time", True), ("state_rate_hz", 10),
                        ("command_timeout_s", 5.0)):
        (res,) = probe.set_parameters("/sim", {name: value})
        assert not res.successful and "read-only" in res.reason.lower(), (name, res.reason)


def test_malformed_commands_are_refused_counted_and_logged_once(procs, probe) -> None:
    # A long watchdog keeps the good command fresh while the feed pauses for the burst: a
    # malformed message that were accepted would be applied, and seen (10 s: the allowed most)
    sim = SimWatch(procs, probe, "-p", "command_timeout_s:=10.0")
    feeding = probe.node.create_timer(0.05, lambda: sim.send(OPEN_LEFT, GOOD_PA))
    rosproc.wait_for(lambda: list(sim.applied_valves.last().data) == OPEN_LEFT, 10,
                     "the good command applied")
    # The feed stops before the burst: the simulation's subscriptions keep the last 10 samples
    # (COMMAND_QOS), and on a loaded machine a 20 Hz feed queued behind the burst pushed some of
    # its 9 setpoint messages out before the node took them
    feeding.cancel()
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Float64MultiArray, UInt8MultiArray

    from snake_msgs_py.messages import COMMAND_QOS

    # The burst goes out on writers of its own that keep all 15 until acknowledged: on the
    # feeding writers (KEEP_LAST 10) a slow reader would lose some to the 20 Hz feed.
    deep = QoSProfile(depth=100, reliability=COMMAND_QOS.reliability,
                      durability=COMMAND_QOS.durability, history=COMMAND_QOS.history)
    bad_valves = probe.publisher(TOPIC_VALVE_STATES, UInt8MultiArray, deep)
    bad_pa = probe.publisher(TOPIC_PRESSURE_SETPOINTS, Float64MultiArray, deep)
    probe.wait_for_matched(bad_valves)
    probe.wait_for_matched(bad_pa)
    bad = [("valve_states wrong length", bad_valves, UInt8MultiArray(data=[1, 1, 1])),
           ("valve_states out of range", bad_valves, UInt8MultiArray(data=[2, 1, 1, 1, 1, 1])),
           ("pressure_setpoints wrong length", bad_pa, Float64MultiArray(data=[1e5])),
           ("pressure_setpoints not finite", bad_pa,
            Float64MultiArray(data=[math.nan, 1e5, 1e5])),
           ("pressure_setpoints out of range", bad_pa,
            Float64MultiArray(data=[0.9e6, 0.9e6, 0.9e6]))]
    for _, pub, msg in bad:
        for _ in range(3):
            pub.publish(msg)
    d = sim.wait_diag(lambda d: int(d["commands refused"]) >= 15, "15 refusals counted", 60.0)
    for kind, _, _ in bad:
        assert d[f"refused {kind}"] == "3", (kind, d)
    assert int(d["commands accepted"]) > 0
    # never applied: the valves only ever as commanded (or vented before the first command),
    # and the pressure never above the good one
    seen = {tuple(m.data) for m in sim.applied_valves.messages()}
    assert seen <= {tuple(OPEN_LEFT), (0,) * 6} and tuple(OPEN_LEFT) in seen, seen
    assert max(max(m.data) for m in sim.applied_pa.messages()) <= GOOD_PA[0] + 1.0
    log = sim.proc.stop() == 0 and sim.proc.stderr() + sim.proc.stdout()
    assert log, sim.proc.output()
    for kind, _, _ in bad:
        assert log.count(f"refused a {kind} command") == 1, (kind, log)


def test_silence_vents_the_chambers(procs, probe) -> None:
    sim = SimWatch(procs, probe)
    feeding = probe.node.create_timer(0.05, lambda: sim.send(OPEN_LEFT, GOOD_PA))
    rosproc.wait_for(lambda: list(sim.applied_valves.last().data) == OPEN_LEFT
                     and min(sim.applied_pa.last().data) > 0.1e6, 10, "the command applied")
    sim.wait_diag(lambda d: d["commands accepted"] != "0", "a report while commands flow")
    assert sim.diagnostics()["watchdog"] == "ok"
    feeding.cancel()
    rosproc.wait_for(lambda: not any(sim.applied_valves.last().data), 10, "the chambers vented")
    # 0.5 s of silence in the simulation's own time (a stall of this process only delays what
    # it sees): a watchdog of another length, or none, fails
    silence = _silence_before_vent(sim)
    assert 0.5 - LOG_RESOLUTION_S <= silence <= 0.5 + max_tick_s(1.0) + LOG_RESOLUTION_S, silence
    rosproc.wait_for(lambda: max(sim.applied_pa.last().data) < 1e3, 10, "pressures at zero")
    d = sim.wait_diag(lambda d: d["watchdog"].startswith("tripped"), "the watchdog reported")
    assert sim.diag.last().status[0].level == b"\x01"  # WARN
    # commands again: it follows them again
    feeding = probe.node.create_timer(0.05, lambda: sim.send(OPEN_LEFT, GOOD_PA))
    rosproc.wait_for(lambda: list(sim.applied_valves.last().data) == OPEN_LEFT, 10,
                     "the command applied after the silence")
    sim.wait_diag(lambda d: d["watchdog"] == "ok", "the watchdog released")
    feeding.cancel()
    assert d["commands refused"] == "0"


def test_commands_ending_with_the_safe_state_are_a_stop_not_a_fault(procs, probe) -> None:
    """A gait that stops (or exits) sends the safe state last: its expiry vents nothing more,
    logs no WARN and leaves /diagnostics' watchdog ok. (A gait gone silent mid-pattern trips
    it: test_silence_vents_the_chambers.)"""
    sim = SimWatch(procs, probe)
    feeding = probe.node.create_timer(0.05, lambda: sim.send(OPEN_LEFT, GOOD_PA))
    rosproc.wait_for(lambda: list(sim.applied_valves.last().data) == OPEN_LEFT, 10,
                     "the command applied")
    feeding.cancel()
    stopping = probe.node.create_timer(0.05, lambda: sim.send([0] * 6, [0.0] * 3))
    rosproc.wait_for(lambda: not any(sim.applied_valves.last().data)
                     and max(sim.applied_pa.last().data) < 1e3, 10, "the safe state applied")
    stopping.cancel()
    rosproc.wait_for(lambda: "commands ended with the safe state" in sim.proc.stderr(), 10,
                     "the stop noted")
    d = sim.wait_diag(lambda d: d["command age s"] != "never"
                      and float(d["command age s"]) > 1.0, "a report after the expiry")
    assert d["watchdog"] == "ok", d
    assert sim.diag.last().status[0].level == b"\x00", sim.diag.last().status[0]  # OK
    assert "watchdog vented" not in sim.proc.stderr(), sim.proc.stderr()
    assert not any(sim.applied_valves.last().data)


#: The watchdog's log line: when it vented, and when the older half of the last command came.
def _silence_before_vent(sim: SimWatch) -> float:
    """Simulated seconds from the last command to the latest watchdog vent, as the node logs
    them (its own clock: the times the watchdog itself compares)."""
    rosproc.wait_for(lambda: bool(VENT_LOG.search(sim.proc.stderr())), 10, "the watchdog's log")
    vented, last = map(float, VENT_LOG.findall(sim.proc.stderr())[-1])
    return vented - last


#: The log's times are rounded to 0.1 ms: a difference of exactly 0.5 s can print as 0.4999.
def test_silence_vents_after_half_a_second_of_sim_time(procs, probe) -> None:
    """At 10x real time the watchdog counts simulated seconds: 0.5 s of them, in the node's
    time. The feeding comes from this process: should it stall past 0.05 s of wall time (0.5 s
    of sim time), the watchdog trips then too, rightly; only the last trip, after the feeding
    stopped, is measured."""
    sim = SimWatch(procs, probe, "-p", "use_sim_time:=true", "-p", "real_time_factor:=10.0",
                   "-p", "state_rate_hz:=500")
    feeding = probe.node.create_timer(0.01, lambda: sim.send(OPEN_LEFT, GOOD_PA))
    rosproc.wait_for(lambda: list(sim.applied_valves.last().data) == OPEN_LEFT
                     and min(sim.applied_pa.last().data) > 0.1e6, 10, "the command applied")
    sim.wait_diag(lambda d: d["watchdog"] == "ok" and d["commands accepted"] != "0",
                  "a report while commands flow")
    feeding.cancel()
    trips_before = sim.proc.stderr().count("watchdog vented")
    rosproc.wait_for(lambda: sim.proc.stderr().count("watchdog vented") > trips_before, 30,
                     "the watchdog to trip after the feeding stopped")
    rosproc.wait_for(lambda: not any(sim.applied_valves.last().data), 10, "the chambers vented")
    silence = _silence_before_vent(sim)
    assert 0.5 - LOG_RESOLUTION_S <= silence <= 0.5 + max_tick_s(10.0) + LOG_RESOLUTION_S, \
        silence
    d = sim.wait_diag(lambda d: d["watchdog"].startswith("tripped"), "the watchdog reported")
    assert d["commands refused"] == "0"


def test_bad_start_values_are_refused_with_the_range(ros_env) -> None:
    for args, words in ((["-p", "real_time_factor:=5.0"], ["real_time_factor = 5", "1.0"]),
                        (["-p", "step_s:=0.5"], ["step_s", "0.05"]),
                        (["-p", "robot_params:=/nonexistent.yaml"], ["/nonexistent.yaml"])):
        proc = rosproc.NodeProcess.executable(ros_env, "sim", *args)
        code = proc.wait(30)
        assert code == 2, proc.output()
        for word in words:
            assert word in proc.stderr(), (word, proc.output())
