"""The gait node in its own process, measured from its topics in its own (simulated) time.

The gait runs on /clock from the probe, in lock-step (rosproc.SteppedClock, 5 ms steps; the gait
answers every step at publish_rate_hz 1000): each valve message is stamped with the simulated
time it answers, so the pattern's timing is measured exactly to a step, however loaded the
machine is. Edge jitter on the system clock is a benchmark's (benchmarks/bench_gait_timing.py).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from snake_msgs_py.contract import TOPIC_PRESSURE_SETPOINTS, TOPIC_VALVE_STATES
from snake_msgs_py.messages import SERVICE_GAIT_ENABLE
from tests.support import rosproc

pytestmark = pytest.mark.ros

PERIOD = 1.0
#: 2 x 20 % is 40 %, not 60 %: a head-tail swap cannot look like the forward pattern.
SHIFT = 20
#: The simulated clock's step. Edges fall on steps (anchor, period and lags are multiples).
STEP_S = 0.005
#: An edge is stamped with the step that published it, or rarely a step later (a /clock tick
#: lost on the way, a message that overtakes the lock-step: rosproc.SteppedClock).
TOL_S = 2 * STEP_S + 1e-6  # (plus float rounding of the stamps)
#: Where the clock starts: not at 0, as a simulation's clock does not either.
CLOCK_START_S = 100.0


class GaitWatch:
    """A running gait on the probe's stepped clock, and what the probe records of it."""

    def __init__(self, procs: rosproc.ProcessGroup, probe: rosproc.Probe, *args: str) -> None:
        from std_msgs.msg import Float64MultiArray, UInt8MultiArray

        from snake_msgs_py.messages import COMMAND_QOS

        self.probe = probe
        self.valves = probe.record(TOPIC_VALVE_STATES, UInt8MultiArray, COMMAND_QOS)
        self.pressures = probe.record(TOPIC_PRESSURE_SETPOINTS, Float64MultiArray, COMMAND_QOS)
        self.proc = procs.executable("gait", "-p", f"period:={PERIOD}",
                                     "-p", f"shift_percent:={SHIFT}", "-p", "use_sim_time:=true",
                                     "-p", "publish_rate_hz:=1000", *args)
        probe.wait_for_node_subscribed("/clock", "/gait")
        probe.wait_for_publishers(TOPIC_VALVE_STATES)
        self.clock = rosproc.SteppedClock(probe, self.valves, CLOCK_START_S, STEP_S,
                                          also_stamp=[self.pressures]).start()
        rosproc.wait_for(lambda: self.now() >= CLOCK_START_S, 60, "the gait to answer the clock")

    def now(self) -> float:
        """Simulated time of the newest valve message that answers a tick (the gait's first,
        sent when it starts and before the clock runs, answers none: its time is NaN)."""
        return next((s.sim for s in reversed(self.valves.snapshot()) if s.sim == s.sim),
                    -math.inf)

    def wait_periods(self, n: float) -> None:
        """Until n more periods of simulated time have been answered."""
        self.wait_until(self.now() + n * PERIOD, timeout=60 + 30 * n)

    def wait_until(self, t: float, timeout: float) -> None:
        """Until the gait has answered the clock up to simulated time t."""
        try:
            rosproc.wait_for(lambda: self.now() >= t, timeout, f"valve states up to t = {t:g} s")
        except TimeoutError as exc:
            raise TimeoutError(f"{exc}: {len(self.valves)} messages, the last at t = "
                               f"{self.now():g} s; clock at {self.clock.now():g} s, "
                               f"{self.clock.unanswered} ticks unanswered; gait alive: "
                               f"{self.proc.alive()}\n{self.proc.output()[-2000:]}") from None

    def setpoints(self) -> list[tuple[float, tuple[float, ...]]]:
        """(simulated time, setpoints) of the running gait (as `running` for the valves: the
        zero setpoints sent while it waited for /clock are dropped)."""
        out = [(s.sim, tuple(s.msg.data)) for s in self.pressures.snapshot() if s.sim == s.sim]
        first = next((i for i, (_, p) in enumerate(out) if any(p)), len(out))
        return out[first:]

    def samples(self, since: float = -np.inf) -> list[tuple[float, tuple[int, ...]]]:
        """(simulated time, valves) of every message of the running gait from `since` on. After
        a restart the stopped gait's last safe state can carry the same tick as the start: the
        samples begin, as `running`'s do, with the first valve open."""
        return from_first_open([x for x in running(self.valves) if x[0] >= since])

    def logged_boundary(self, after: int = 0) -> float:
        """The boundary of the `after`-th logged change (`new gait ... from t = X s`)."""
        found = re.findall(r"new gait .* from t = ([0-9.]+) s", self.proc.stderr())
        assert len(found) > after, self.proc.output()
        return float(found[after])


def running(rec: rosproc.Recorder) -> list[tuple[float, tuple[int, ...]]]:
    """(simulated time, valves) from the gait's start on. The safe state the gait sends once
    while it waits for /clock can arrive after the clock has started (DDS matches late under
    load) and get a tick's time: it is dropped. At its start the leading segment opens, so
    the running pattern begins with a valve open."""
    return from_first_open([(s.sim, tuple(bytes(s.msg.data))) for s in rec.snapshot()
                            if s.sim == s.sim])


def from_first_open(samples: list[tuple[float, tuple[int, ...]]]
                    ) -> list[tuple[float, tuple[int, ...]]]:
    """`samples` from the first with a valve open on (the safe states before it dropped)."""
    first = next((i for i, (_, v) in enumerate(samples) if any(v)), len(samples))
    return samples[first:]


def edges(samples: list[tuple[float, tuple[int, ...]]], k: int, rising: bool = True
          ) -> list[float]:
    """Simulated times at which valve k opened (or vented): changes only, never the first
    message (which is the start, not an edge)."""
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
    assert {p for _, p in gait.setpoints()} == {(0.55e6,) * 3}
    res = probe.set_parameters("/gait", {"direction": "reverse"})
    assert res[0].successful, res[0].reason
    # every segment runs the new pattern at most one old and two new periods after it
    start = gait.logged_boundary() + 3 * PERIOD
    gait.wait_until(start + 3.2 * PERIOD, 200)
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
    requested = gait.now()
    (res,) = probe.set_parameters("/gait", {"period": new_period})
    assert res.successful, res.reason
    boundary = gait.logged_boundary()
    gait.wait_until(boundary + PERIOD + 4 * new_period, 200)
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
    old = [u for u in head_ups if u < boundary - TOL_S]
    assert len(old) >= 2 and np.allclose(np.diff(old), PERIOD, atol=TOL_S), old
    # the switch is at the first old boundary after the request, and the head opens there
    phase = (boundary - old[0]) / PERIOD
    assert abs(phase - round(phase)) * PERIOD <= TOL_S, (boundary, old)
    assert requested - TOL_S <= boundary, (requested, boundary)
    assert any(abs(u - boundary) <= TOL_S for u in head_ups), (boundary, head_ups)
    # and from there on the new period
    after = [u for u in head_ups if u >= boundary - TOL_S]
    assert len(after) >= 4 and np.allclose(np.diff(after), new_period, atol=TOL_S), after
    # all three setpoints are one value at every moment (they change together)
    assert all(len(set(p)) == 1 for _, p in gait.setpoints())


def test_a_setpoint_change_reaches_every_segment_at_the_boundary(procs, probe) -> None:
    """The README's promise: a change takes effect at the next period boundary. Measured on the
    node: every setpoint changes there, none before, together (no mixed setpoints)."""
    gait = GaitWatch(procs, probe, "-p", "pressure:=0.55")
    gait.wait_periods(1.2)
    (res,) = probe.set_parameters("/gait", {"pressure": 0.6})
    assert res.successful, res.reason
    boundary = gait.logged_boundary()
    gait.wait_until(boundary + 0.2, 100)
    setpoints = gait.setpoints()
    seen = {p for _, p in setpoints}
    assert seen == {(0.55e6,) * 3, (0.6e6,) * 3}, seen  # never mixed
    first_new = next(t for t, p in setpoints if p == (0.6e6,) * 3)
    assert abs(first_new - boundary) <= TOL_S, (first_new, boundary)
    assert all(p == (0.6e6,) * 3 for t, p in setpoints if t > first_new), "went back"
    assert all(p == (0.55e6,) * 3 for t, p in setpoints if t < boundary - TOL_S)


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
    since = gait.now()
    gait.wait_periods(3.2)
    check_pattern(gait.samples(since=since), leader=2, lagger=0)
    assert gait.pressures.last().data.tolist() == [0.5e6] * 3
    assert gait.proc.alive()
    log = gait.proc.stderr() + gait.proc.stdout()
    for refusal in ("pressure = 2.0 MPa refused", "period = 0.0 s refused"):
        assert refusal in log and "keeping the running values" in log, log

def test_stop_and_start_by_service_and_safe_on_sigint(procs, probe) -> None:
    from builtin_interfaces.msg import Time
    from std_srvs.srv import SetBool

    from snake_msgs_py.contract import TOPIC_GAIT_STARTED_AT
    from snake_msgs_py.messages import LATCHED_QOS

    started_at = probe.record(TOPIC_GAIT_STARTED_AT, Time, LATCHED_QOS)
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
    seen, before = len(started_at), gait.now()
    res = probe.call(SERVICE_GAIT_ENABLE, SetBool, SetBool.Request(data=True))
    assert res.success, res.message
    # the answer as data: the new anchor on the gait's (stepped) clock, at the call
    anchor = rosproc.answer_s(started_at, seen)
    # at the same tick the two read differently by an ulp (ns * 1e-9 against sec + ns * 1e-9)
    assert before - 1e-9 <= anchor < before + PERIOD, (before, anchor)
    seen = len(started_at)  # a start while running answers with the same anchor
    assert probe.call(SERVICE_GAIT_ENABLE, SetBool, SetBool.Request(data=True)).success
    assert rosproc.answer_s(started_at, seen) == anchor
    since = gait.now()
    gait.wait_periods(3.2)
    check_pattern(gait.samples(since=since), leader=2, lagger=0)
    n_before = len(gait.valves)
    assert gait.proc.stop() == 0, gait.proc.output()  # SIGINT: exits cleanly
    rosproc.wait_for(lambda: len(gait.valves) > n_before, 5, "the messages sent on shutdown")
    assert not any(bytes(gait.valves.last().data)), "last valve message is not all vented"
    assert not any(gait.pressures.last().data), "last setpoints are not all zero"


def test_sim_time_autostart_waits_for_the_clock_and_survives_a_jump_back(procs, probe) -> None:
    from builtin_interfaces.msg import Time
    from std_msgs.msg import UInt8MultiArray

    from snake_msgs_py.contract import TOPIC_GAIT_STARTED_AT
    from snake_msgs_py.messages import COMMAND_QOS, LATCHED_QOS

    valves = probe.record(TOPIC_VALVE_STATES, UInt8MultiArray, COMMAND_QOS)
    started_at = probe.record(TOPIC_GAIT_STARTED_AT, Time, LATCHED_QOS)
    gait = procs.executable("gait", "-p", "use_sim_time:=true", "-p", f"period:={PERIOD}",
                            "-p", "publish_rate_hz:=1000")
    probe.wait_for_node_subscribed("/clock", "/gait")
    probe.wait_for_publishers(TOPIC_VALVE_STATES)
    rosproc.wait_for(lambda: "waiting for /clock" in gait.stderr(), 15,
                     "the gait to wait for /clock")
    assert len(valves) <= 1 and not any(any(bytes(m.data)) for m in valves.messages()), \
        "a valve opened before the clock ran"
    clock = rosproc.SteppedClock(probe, valves, CLOCK_START_S, STEP_S).start()
    anchor = rosproc.answer_s(started_at, 0, 60)  # autostart publishes its anchor too
    # at the clock's start (its first tick or the next), not at t = 0
    assert CLOCK_START_S <= anchor <= CLOCK_START_S + 2 * STEP_S, anchor

    def head_ups() -> list[float]:
        return edges(running(valves), 4, True)  # changes only: the start message is no edge

    rosproc.wait_for(lambda: len(head_ups()) >= 3, 120, "three head openings")
    ups = head_ups()
    # the head leads: it opens at the anchor and every period after (the first opening counted
    # is the anchor's own only if the start message was vented, which it is not: so anchor + T)
    assert np.allclose(np.diff(ups[:3]), PERIOD, atol=TOL_S), ups
    assert all(abs((u - anchor) / PERIOD - round((u - anchor) / PERIOD)) * PERIOD <= TOL_S
               for u in ups[:3]), (anchor, ups)
    # a restarted simulation: the clock jumps back; the pattern restarts there, on its grid
    n_before = len(ups)
    clock.jump_to(10.0)
    rosproc.wait_for(lambda: "clock jumped back" in gait.stderr(), 60, "the restart")
    rosproc.wait_for(lambda: len([u for u in head_ups() if u < 50.0]) >= 4, 120,
                     "head openings after the jump")
    jumped = re.search(r"clock jumped back from [0-9.]+ s to ([0-9.]+) s", gait.stderr())
    assert jumped, gait.output()
    restart = float(jumped.group(1))
    assert 10.0 <= restart <= 10.0 + 2 * STEP_S, restart
    after = [u for u in head_ups()[n_before:] if u < 50.0]
    assert len(after) >= 4, after
    phases = [(u - restart) / PERIOD for u in after]
    assert all(p > 0 and abs(p - round(p)) * PERIOD <= TOL_S for p in phases), \
        (restart, after)
    assert np.allclose(np.diff(after), PERIOD, atol=TOL_S), (restart, after)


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
