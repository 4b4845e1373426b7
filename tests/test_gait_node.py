"""The gait node in its own process, measured from its topics."""

from __future__ import annotations

import numpy as np
import pytest

from snake_msgs_py.contract import TOPIC_PRESSURE_SETPOINTS, TOPIC_VALVE_STATES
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


def test_refused_parameters_leave_the_pattern_running(procs, probe) -> None:
    gait = GaitWatch(procs, probe, "-p", "pressure:=0.5")
    for name, value, words in (("pressure", 2.0, ["2.0", "0.65"]),
                               ("period", 0.0, ["0.0", "0.2", "60"]),
                               ("direction", "sideways", ["sideways", "forward", "reverse"]),
                               ("pressure", 0.0, ["0.0", "above 0"]),
                               ("max_pressure", 0.9, ["read-only"])):
        (res,) = probe.set_parameters("/gait", {name: value})
        assert not res.successful, (name, value)
        for word in words:
            assert word in res.reason, (name, value, res.reason)
    assert probe.get_parameters("/gait", ["pressure", "period", "direction"]) == {
        "pressure": 0.5, "period": PERIOD, "direction": "forward"}
    since = gait.valves.snapshot()[-1].t
    gait.wait_periods(3.2)
    check_pattern(gait.samples(since=since), leader=2, lagger=0)
    assert gait.pressures.last().data.tolist() == [0.5e6] * 3
    assert gait.proc.alive()


def test_stop_and_start_by_service_and_safe_on_sigint(procs, probe) -> None:
    from std_srvs.srv import SetBool

    gait = GaitWatch(procs, probe)
    gait.wait_periods(0.5)
    res = probe.call("/gait/enable", SetBool, SetBool.Request(data=False))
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
    res = probe.call("/gait/enable", SetBool, SetBool.Request(data=True))
    assert res.success and "anchored" in res.message, res.message
    since = gait.valves.snapshot()[-1].t
    gait.wait_periods(3.2)
    check_pattern(gait.samples(since=since), leader=2, lagger=0)
    n_before = len(gait.valves)
    assert gait.proc.stop() == 0, gait.proc.output()  # SIGINT: exits cleanly
    rosproc.wait_for(lambda: len(gait.valves) > n_before, 5, "the messages sent on shutdown")
    assert not any(bytes(gait.valves.last().data)), "last valve message is not all vented"
    assert not any(gait.pressures.last().data), "last setpoints are not all zero"


def test_bad_start_values_are_refused_with_the_range(ros_env) -> None:
    for arg, words in (("pressure:=2.0", ["2.0", "0.65"]),
                       ("direction:=sideways", ["sideways", "forward"]),
                       ("mode:=gallop", ["gallop", "peristaltic"])):
        proc = rosproc.NodeProcess.executable(ros_env, "gait", "-p", arg)
        code = proc.wait(30)
        assert code == 2, proc.output()
        for word in words:
            assert word in proc.stderr(), proc.output()
