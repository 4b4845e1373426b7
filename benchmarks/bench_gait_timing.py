"""Valve edge timing of the gait node against its ideal schedule. Prints figures; asserts nothing.

    python -m benchmarks.bench_gait_timing [--duration 60] [--period 0.5] [--rate 20]

The gait runs in its own process on the system clock. It is started through /gait/enable,
whose answer gives the anchor (the pattern's t = 0 on the node clock); the ideal time of every
edge follows from it (snake_control.gait.scheduler, the same pure code). A probe in this process
records valve_states with the system clock at receipt, so each figure is the whole way from the
gait's timer to a subscriber: timer wake-up + publish + DDS delivery on localhost.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from benchmarks import described
from benchmarks.load import load_reported
from benchmarks.procstat import cpu_seconds
from tests.support import rosproc


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=described(__doc__))
    parser.add_argument("--duration", type=float, default=60.0, help="wall seconds to record")
    parser.add_argument("--period", type=float, default=0.5, help="gait period, s")
    parser.add_argument("--shift", type=int, default=33, help="shift_percent")
    parser.add_argument("--rate", type=int, default=20, help="publish_rate_hz")
    parser.add_argument("--events", action="store_true",
                        help="receive with rclpy's EventsExecutor (less receive overhead)")
    args = parser.parse_args(argv)

    from builtin_interfaces.msg import Time
    from std_msgs.msg import UInt8MultiArray
    from std_srvs.srv import SetBool

    from snake_control.gait.scheduler import GaitScheduler, GaitSettings
    from snake_msgs_py.contract import TOPIC_GAIT_STARTED_AT, TOPIC_VALVE_STATES
    from snake_msgs_py.messages import COMMAND_QOS, LATCHED_QOS, SERVICE_GAIT_ENABLE

    with tempfile.TemporaryDirectory(prefix="bench-gait-") as tmp:
        rosproc.isolate_this_process(Path(tmp) / "log")
        with rosproc.ros_env(Path(tmp) / "ros_log") as env:
            group = rosproc.ProcessGroup(env)
            probe = rosproc.Probe(env.domain_id, events_executor=args.events)
            try:
                rec = probe.record(TOPIC_VALVE_STATES, UInt8MultiArray, COMMAND_QOS)
                gait = group.executable("gait", "-p", "autostart:=false",
                                        "-p", f"period:={args.period}",
                                        "-p", f"shift_percent:={args.shift}",
                                        "-p", f"publish_rate_hz:={args.rate}")
                probe.wait_for_publishers(TOPIC_VALVE_STATES)
                probe.wait_for_messages(rec, 1)
                started_at = probe.record(TOPIC_GAIT_STARTED_AT, Time, LATCHED_QOS)
                seen = len(started_at)
                res = probe.call(SERVICE_GAIT_ENABLE, SetBool, SetBool.Request(data=True))
                assert res.success, res.message
                anchor = rosproc.answer_s(started_at, seen)
                cpu0 = cpu_seconds(gait.pid)
                end = anchor + args.duration
                rosproc.wait_for(lambda: rec.snapshot()[-1].wall >= end, args.duration + 30,
                                 "the recording")
                cpu = (cpu_seconds(gait.pid) - cpu0) / args.duration
            finally:
                probe.close()
                group.stop_all()

    # from the start message on (the change from the stopped state is not an edge)
    samples = [s for s in rec.snapshot() if s.wall >= anchor]
    ideal = GaitScheduler(GaitSettings(period_s=args.period, shift_percent=float(args.shift)),
                          0.0)
    edges = []  # (ideal time since the anchor, valve index) of every change
    t = -1e-3
    while t < args.duration + 1.0:
        before = ideal.command_at(t).valves
        t = ideal.next_event_after(t)
        after = ideal.command_at(t).valves
        edges += [(t, k) for k in range(6) if before[k] != after[k]]
    errors = []
    prev = tuple(bytes(samples[0].msg.data))
    for s in samples[1:]:
        cur = tuple(bytes(s.msg.data))
        for k in range(6):
            if cur[k] != prev[k]:
                since = s.wall - anchor
                nearest = min((abs(since - te), since - te) for te, kk in edges if kk == k)
                errors.append(nearest[1])
        prev = cur
    e = np.array(errors) * 1e3
    a = np.abs(e)
    print(f"gait valve edges: {len(e)} changes over {args.duration:g} s, period "
          f"{args.period:g} s, shift {args.shift} %, publish_rate_hz {args.rate}")
    print(f"  late by (ms, receipt minus ideal): p50 {np.percentile(e, 50):.3f}  "
          f"p99 {np.percentile(e, 99):.3f}  max {e.max():.3f}  min {e.min():.3f}")
    print(f"  |error| p50 {np.percentile(a, 50):.3f} ms  p99 {np.percentile(a, 99):.3f} ms "
          f"(target p99 < 2 ms)")
    print(f"  gait CPU: {cpu * 100:.1f} % of one core")
    return 0


if __name__ == "__main__":
    with load_reported():
        status = main()
    raise SystemExit(status)
