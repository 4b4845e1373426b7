"""The gait node in its own process, measured from its topics."""

from __future__ import annotations

import numpy as np
import pytest

from snake_msgs_py.contract import TOPIC_PRESSURE_SETPOINTS, TOPIC_VALVE_STATES
from snake_msgs_py.messages import SERVICE_GAIT_ENABLE
from tests import rosproc

pytestmark = pytest.mark.ros

PERIOD = 1.0
#: 2 x 20 % is 40 %, not 60 %: a head-tail swap cannot look like the forward pattern.
SHIFT = 20
#: Edge times are measured where the probe receives them: allow for delivery and scheduling.
TOL_S = 0.04


class GaitWatch:
    """A running gait and what the probe records of it."""

    def __init__(self, procs: rosproc.ProcessGroup, probe: rosproc.Probe, *args: str) -> None:
        from std_msgs.msg import Float64MultiArray, UInt8MultiArray

        from snake_msgs_py.messages import COMMAND_QOS

        self.probe = probe
        self.valves = probe.record(TOPIC_VALVE_STATES, UInt8MultiArray, COMMAND_QOS)
        self.pressures = probe.record(TOPIC_PRESSURE_SETPOINTS, Float64MultiArray, COMMAND_QOS)
        self.proc = procs.executable("gait", "-p", f"period:={PERIOD}",
                                     "-p", f"shift_percent:={SHIFT}", *args)
        probe.wait_for_publishers(TOPIC_VALVE_STATES)
        probe.wait_for_messages(self.valves, 1)

    def wait_periods(self, n: float) -> None:
        """Until n more periods of messages have arrived (the gait's own pace)."""
        start = len(self.valves)
        first = self.valves.snapshot()[-1].t
        rosproc.wait_for(lambda: len(self.valves) > start
                         and self.valves.snapshot()[-1].t - first >= n * PERIOD,
                         timeout=n * PERIOD * 3 + 10, what=f"{n} periods of valve states")

    def samples(self, since: float = 0.0) -> list[tuple[float, tuple[int, ...]]]:
        return [(s.t, tuple(bytes(s.msg.data))) for s in self.valves.snapshot() if s.t >= since]


def edges(samples: list[tuple[float, tuple[int, ...]]], k: int, rising: bool = True
          ) -> list[float]:
    """Receive times at which valve k opened (or vented)."""
    return [t for (t, v), (_, p) in zip(samples[1:], samples[:-1], strict=True)
            if v[k] != p[k] and bool(v[k]) == rising]


def check_pattern(samples: list[tuple[float, tuple[int, ...]]], leader: int, lagger: int,
                  peristaltic: bool = False) -> None:
    """50 % duty, the right valve's relation to the left, and the segments' lags."""
    for _, v in samples:
        for s in range(3):
            assert (v[2 * s] == v[2 * s + 1]) if peristaltic else (v[2 * s] != v[2 * s + 1]), v
    for k in range(6):
        ups, downs = edges(samples, k, True), edges(samples, k, False)
        assert len(ups) >= 2 and len(downs) >= 2, (k, ups, downs)
        assert np.allclose(np.diff(ups), PERIOD, atol=TOL_S), (k, ups)
        # open for half the period: each opening to the next venting
        widths = [d - u for u in ups for d in downs if 0 < d - u < PERIOD][:3]
        assert widths and np.allclose(widths, PERIOD / 2, atol=TOL_S), (k, widths)
    lag = SHIFT / 100 * PERIOD
    lead_ups = edges(samples, 2 * leader, True)
    for seg, n_lags in ((1, 1), (lagger, 2)):
        ups = edges(samples, 2 * seg, True)
        delays = [(u - lead_ups[0]) % PERIOD for u in ups]
        expected = (n_lags * lag) % PERIOD
        assert all(abs(d - expected) <= TOL_S or abs(d - expected) >= PERIOD - TOL_S
                   for d in delays), (seg, delays, expected)


def test_valve_pattern_setpoints_and_reverse(procs, probe) -> None:
    gait = GaitWatch(procs, probe, "-p", "pressure:=0.55")
    gait.wait_periods(3.2)
    check_pattern(gait.samples(), leader=2, lagger=0)
    assert {tuple(m.data) for m in gait.pressures.messages()} == {(0.55e6,) * 3}
    res = probe.set_parameters("/gait", {"direction": "reverse"})
    assert res[0].successful, res[0].reason
    start = gait.valves.snapshot()[-1].t + 2 * PERIOD  # after the switch-over
    gait.wait_periods(5.5)
    check_pattern(gait.samples(since=start), leader=0, lagger=2)  # the tail leads


def test_peristaltic_mode(procs, probe) -> None:
    gait = GaitWatch(procs, probe, "-p", "mode:=peristaltic")
    gait.wait_periods(3.2)
    check_pattern(gait.samples(), leader=2, lagger=0, peristaltic=True)


def test_period_change_at_a_boundary_without_short_pulses(procs, probe) -> None:
    """Runtime switch 1.0 s -> 0.6 s on the node: from an old period boundary, no cut pulse."""
    new_period = 0.6
    gait = GaitWatch(procs, probe)
    gait.wait_periods(2.2)
    requested = gait.valves.snapshot()[-1].t
    (res,) = probe.set_parameters("/gait", {"period": new_period})
    assert res.successful, res.reason
    gait.wait_periods(4.5)
    samples = gait.samples()
    # every pulse (open or vented) at least half of the shorter period
    for k in range(6):
        changes = [t for (t, v), (_, p) in zip(samples[1:], samples[:-1], strict=True)
                   if v[k] != p[k]]
        pulses = np.diff(changes)
        assert len(pulses) >= 8, (k, changes)
        assert pulses.min() >= new_period / 2 - TOL_S, (k, pulses.round(3).tolist())
    # the head leads (lag 0): its openings are the old schedule's period boundaries
    head_ups = edges(samples, 4, True)
    old = [u for u in head_ups if u < requested]
    assert len(old) >= 2 and np.allclose(np.diff(old), PERIOD, atol=TOL_S), old
    later = [u for u in head_ups if u > requested]
    spacing = np.diff(later)
    first_new = next(u for u, d in zip(later, spacing, strict=False)
                     if abs(d - new_period) <= TOL_S)
    phase = (first_new - old[0]) / PERIOD
    assert abs(phase - round(phase)) * PERIOD <= TOL_S, (first_new, old, phase)
    assert requested < first_new <= requested + PERIOD + TOL_S, (requested, first_new)
    # and from there on the new period
    after = [u for u in later if u >= first_new - TOL_S]
    assert len(after) >= 4 and np.allclose(np.diff(after), new_period, atol=TOL_S), after


def test_refused_parameters_leave_the_pattern_running(procs, probe) -> None:
    gait = GaitWatch(procs, probe, "-p", "pressure:=0.5")
    for name, value, words in (
            ("pressure", 2.0, ["pressure = 2.0 MPa", "at most max_pressure = 0.65 MPa"]),
            ("period", 0.0, ["period = 0.0 s", "0.2 to 60 s"]),
            ("period", 61.0, ["period = 61.0 s", "0.2 to 60 s"]),
            ("shift_percent", 101, ["shift_percent = 101.0 %", "0 to 100 %"]),
            ("publish_rate_hz", 0, ["publish_rate_hz = 0 Hz", "1 to 1000 Hz"]),
            ("direction", "sideways", ["sideways", "forward", "reverse"]),
            ("pressure", 0.0, ["pressure = 0.0 MPa", "above 0 MPa"]),
            ("use_sim_time", True, ["use_sim_time", "read at start only"]),
            ("max_pressure", 0.9, ["read-only"])):
        (res,) = probe.set_parameters("/gait", {name: value})
        assert not res.successful, (name, value)
        for word in words:
            assert word in res.reason, (name, value, res.reason)
    # the ranges are still there for introspection (rcl_interfaces/DescribeParameters)
    from rcl_interfaces.srv import DescribeParameters

    desc = probe.call("/gait/describe_parameters", DescribeParameters,
                      DescribeParameters.Request(names=["pressure", "period"])).descriptors
    assert (desc[0].floating_point_range[0].from_value,
            desc[0].floating_point_range[0].to_value) == (0.0, 0.65)
    assert (desc[1].floating_point_range[0].from_value,
            desc[1].floating_point_range[0].to_value) == (0.2, 60.0)
    assert probe.get_parameters("/gait", ["pressure", "period", "direction"]) == {
        "pressure": 0.5, "period": PERIOD, "direction": "forward"}
    since = gait.valves.snapshot()[-1].t
    gait.wait_periods(3.2)
    check_pattern(gait.samples(since=since), leader=2, lagger=0)
    assert gait.pressures.last().data.tolist() == [0.5e6] * 3
    assert gait.proc.alive()
    log = gait.proc.stderr() + gait.proc.stdout()
    for refusal in ("pressure = 2.0 MPa refused", "period = 0.0 s refused"):
        assert refusal in log and "keeping the running values" in log, log

def test_stop_and_start_by_service_and_safe_on_sigint(procs, probe) -> None:
    from std_srvs.srv import SetBool

    gait = GaitWatch(procs, probe)
    gait.wait_periods(0.5)
    res = probe.call(SERVICE_GAIT_ENABLE, SetBool, SetBool.Request(data=False))
    assert res.success, res.message
    answered = len(gait.valves)
    gait.wait_periods(1.0)
    msgs = gait.valves.messages()
    # the safe state went out with the answer (the reply and the topic are separate DDS
    # writers, so allow a message or two in flight), and nothing but it after
    first_safe = next((i for i in range(max(0, answered - 3), len(msgs))
                       if not any(bytes(msgs[i].data))), None)
    assert first_safe is not None and first_safe <= answered + 2, (first_safe, answered)
    assert all(not any(bytes(m.data)) for m in msgs[first_safe:]), "a valve opened while stopped"
    assert len(msgs) - first_safe >= 10, "the safe state is not repeated while stopped"
    pressures = gait.pressures.messages()[-5:]
    assert all(not any(m.data) for m in pressures)
    res = probe.call(SERVICE_GAIT_ENABLE, SetBool, SetBool.Request(data=True))
    assert res.success and "anchored" in res.message, res.message
    since = gait.valves.snapshot()[-1].t
    gait.wait_periods(3.2)
    check_pattern(gait.samples(since=since), leader=2, lagger=0)
    n_before = len(gait.valves)
    assert gait.proc.stop() == 0, gait.proc.output()  # SIGINT: exits cleanly
    rosproc.wait_for(lambda: len(gait.valves) > n_before, 5, "the messages sent on shutdown")
    assert not any(bytes(gait.valves.last().data)), "last valve message is not all vented"
    assert not any(gait.pressures.last().data), "last setpoints are not all zero"


class FakeClock:
    """/clock from the probe: `t` s, advanced by 5 ms every 5 ms of wall time."""

    STEP_S = 0.005

    def __init__(self, probe: rosproc.Probe, start_s: float) -> None:
        from rosgraph_msgs.msg import Clock

        from snake_msgs_py.messages import CLOCK_QOS

        self.t = start_s
        self._msg = Clock
        self._pub = probe.publisher("/clock", Clock, CLOCK_QOS)
        self._timer = probe.node.create_timer(self.STEP_S, self._tick)

    def _tick(self) -> None:
        from builtin_interfaces.msg import Time

        self.t += self.STEP_S
        ns = round(self.t * 1e9)
        self._pub.publish(self._msg(clock=Time(sec=ns // 1_000_000_000,
                                               nanosec=ns % 1_000_000_000)))

    def stop(self) -> None:
        self._timer.cancel()


def test_sim_time_autostart_waits_for_the_clock_and_survives_a_jump_back(procs, probe) -> None:
    import re

    from std_msgs.msg import UInt8MultiArray

    from snake_msgs_py.messages import COMMAND_QOS

    head_ups: list[float] = []
    clock: list[FakeClock] = []
    last: list[int] = [0]

    def on_valves(msg: UInt8MultiArray) -> None:
        head = bytes(msg.data)[4]
        if head and not last[0] and clock:
            head_ups.append(clock[0].t)  # the fake clock's time at receipt
        last[0] = head

    probe.node.create_subscription(UInt8MultiArray, TOPIC_VALVE_STATES, on_valves, COMMAND_QOS)
    gait = procs.executable("gait", "-p", "use_sim_time:=true", "-p", f"period:={PERIOD}")
    probe.wait_for_node_subscribed("/clock", "/gait")
    probe.wait_for_publishers(TOPIC_VALVE_STATES)
    rosproc.wait_for(lambda: "waiting for /clock" in gait.stderr(), 15,
                     "the gait to wait for /clock")
    clock.append(FakeClock(probe, 100.0))
    rosproc.wait_for(lambda: "anchored at t =" in gait.stderr(), 15, "the gait to start")
    started = re.search(r"anchored at t = ([0-9.]+) s", gait.stderr())
    assert started, gait.output()
    anchor = float(started.group(1))
    assert 100.0 < anchor < 101.0, anchor  # at the clock's start, not at t = 0
    rosproc.wait_for(lambda: len(head_ups) >= 3, 60, "three head openings")
    assert np.allclose(np.diff(head_ups[:3]), PERIOD, atol=TOL_S), head_ups
    # a restarted simulation: the clock jumps back; the pattern restarts and its edges come on
    # time from its own timer again (not only from the 20 Hz repeat)
    n_before = len(head_ups)
    clock[0].t = 10.0
    rosproc.wait_for(lambda: "clock jumped back" in gait.stderr(), 15, "the restart")
    rosproc.wait_for(lambda: len(head_ups) >= n_before + 4, 60, "head openings after the jump")
    after = [u for u in head_ups[n_before:] if u < 50.0]
    assert len(after) >= 4, after
    # the edge timer follows the restarted pattern: edges on its grid, not 20 Hz ticks
    jumped = re.search(r"clock jumped back from [0-9.]+ s to ([0-9.]+) s", gait.stderr())
    assert jumped, gait.output()
    restart = float(jumped.group(1))
    phases = [(u - restart) / PERIOD for u in after]
    assert all(p > -TOL_S and abs(p - round(p)) * PERIOD <= TOL_S for p in phases), \
        (restart, after)
    assert np.allclose(np.diff(after), PERIOD, atol=TOL_S), (restart, after)
    clock[0].stop()


def test_bad_start_values_are_refused_with_the_range(ros_env) -> None:
    for arg, words in (("pressure:=2.0", ["pressure = 2.0 MPa", "max_pressure = 0.65 MPa"]),
                       ("period:=0.1", ["period = 0.1 s", "0.2 to 60 s"]),
                       ("direction:=sideways", ["sideways", "forward"]),
                       ("mode:=gallop", ["gallop", "peristaltic"])):
        proc = rosproc.NodeProcess.executable(ros_env, "gait", "-p", arg)
        code = proc.wait(30)
        assert code == 2, proc.output()
        for word in words:
            assert word in proc.stderr(), proc.output()
