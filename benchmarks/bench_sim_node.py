"""The simulation node's cost at real time, and the highest real-time factor it sustains with
/clock while the gait follows it. Prints figures; asserts nothing.

    python -m benchmarks.bench_sim_node [--window 10] [--factors 1 5 10 20 30 40 60]

Real time: sim (system clock) + gait, CPU of each over the window from /proc.
Sim time: for each factor, sim (use_sim_time, real_time_factor) + gait (use_sim_time, started
through its enable service, with RobotParams' period and shift). The achieved factor is
simulated seconds of /clock per wall second over the window. A factor counts as "sustained"
only if all of these hold: at least 95 % of the factor asked for; the gait kept up (the sim's
/diagnostics never showed the watchdog tripped and counted no refused command); and the
odometry stayed near the offline run (snake_sim.simulate.run_valves): the centre of mass at
the end of the window within 10 % of the offline run's distance (+ 5 mm) of where it ends.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmarks import described
from benchmarks.load import load_reported
from benchmarks.procstat import cpu_seconds
from tests.support import rosproc

PRESSURE_MPA = 0.55


@dataclass
class Figures:
    achieved: float
    cpu_sim: float
    cpu_gait: float
    watchdog_ok: bool = True
    refused: int = 0
    odom_error_m: float = 0.0
    odom_scale_m: float = 0.0

    @property
    def odom_ok(self) -> bool:
        return self.odom_error_m <= 0.1 * self.odom_scale_m + 0.005


def _stamp_s(stamp: object) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)  # type: ignore[attr-defined]


def measure(env: rosproc.RosEnv, window: float, rtf: float | None) -> Figures:
    """The figures of one configuration (CPU as fractions of a core)."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import UInt8MultiArray
    from std_srvs.srv import SetBool

    from snake_msgs_py.contract import (
        TOPIC_APPLIED_VALVES,
        TOPIC_DIAGNOSTICS,
        TOPIC_GAIT_STARTED_AT,
        TOPIC_ODOM,
    )
    from snake_msgs_py.messages import (
        CLOCK_QOS,
        COMMAND_QOS,
        DIAGNOSTICS_QOS,
        LATCHED_QOS,
        SERVICE_GAIT_ENABLE,
        STATE_QOS,
    )
    from snake_sim.params import RobotParams
    from snake_sim.simulate import run_valves

    robot = RobotParams()
    group = rosproc.ProcessGroup(env)
    probe = rosproc.Probe(env.domain_id)
    try:
        time_args = ["-p", "use_sim_time:=true"] if rtf else []
        sim = group.executable("sim", *time_args,
                               *(["-p", f"real_time_factor:={rtf}"] if rtf else []))
        gait = group.executable("gait", *time_args, "-p", "autostart:=false",
                                "-p", f"pressure:={PRESSURE_MPA}",
                                "-p", f"period:={float(robot.period)}",
                                "-p", f"shift_percent:={round(robot.shift_percent)}")
        applied = probe.record(TOPIC_APPLIED_VALVES, UInt8MultiArray, COMMAND_QOS)
        odom = probe.record(TOPIC_ODOM, Odometry, STATE_QOS)
        diag = probe.record(TOPIC_DIAGNOSTICS, DiagnosticArray, DIAGNOSTICS_QOS)
        clock = probe.record("/clock", Clock, CLOCK_QOS) if rtf else None
        if rtf:
            probe.wait_for_node_subscribed("/clock", "/gait", 60)
        probe.wait_for_messages(odom, 1, 60)
        started_at = probe.record(TOPIC_GAIT_STARTED_AT, Time, LATCHED_QOS)
        answers = []

        def started() -> bool:  # refused until the gait has received /clock (sim time)
            answers.append(probe.call(SERVICE_GAIT_ENABLE, SetBool, SetBool.Request(data=True)))
            return bool(answers[-1].success)

        seen = len(started_at)
        rosproc.wait_for(started, 60, "the gait to start", poll_s=0.05)
        anchor = rosproc.answer_s(started_at, seen)
        rosproc.wait_for(lambda: len({bytes(m.data) for m in applied.messages()}) >= 3, 60,
                         "the gait driving the simulation")
        n_diag = len(diag)
        c_sim, c_gait, w0 = cpu_seconds(sim.pid), cpu_seconds(gait.pid), time.monotonic()
        s0 = clock.last().clock if clock else None
        time.sleep(window)  # a measurement window, not a synchronisation
        c_sim, c_gait = cpu_seconds(sim.pid) - c_sim, cpu_seconds(gait.pid) - c_gait
        wall = time.monotonic() - w0
        figures = Figures(1.0, c_sim / wall, c_gait / wall)
        if clock is not None and s0 is not None:
            s1 = clock.last().clock
            figures.achieved = ((s1.sec - s0.sec) + 1e-9 * (s1.nanosec - s0.nanosec)) / wall
        for msg in diag.messages()[n_diag:]:
            values = {kv.key: kv.value for kv in msg.status[0].values}
            figures.watchdog_ok &= values.get("watchdog") == "ok"
            figures.refused = max(figures.refused, int(values.get("commands refused", "0")))
        msgs = odom.messages()
        t = np.array([_stamp_s(m.header.stamp) for m in msgs])
        xy = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in msgs])
        start = xy[t <= anchor][-1] if np.any(t <= anchor) else xy[0]
        ran = float(t[-1] - anchor)
        if ran > 0.1:
            offline = run_valves(PRESSURE_MPA, round(ran, 2))
            moved_offline = offline.com[-1] - offline.com[0]
            moved = np.array([np.interp(anchor + offline.t[-1], t, xy[:, i]) for i in (0, 1)])
            figures.odom_error_m = float(np.linalg.norm(moved - start - moved_offline))
            figures.odom_scale_m = float(np.linalg.norm(moved_offline))
        return figures
    finally:
        probe.close()
        group.stop_all()
        rosproc.shm_clean()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=described(__doc__))
    parser.add_argument("--window", type=float, default=10.0, help="wall seconds per figure")
    parser.add_argument("--factors", type=float, nargs="+",
                        default=[1.0, 5.0, 10.0, 20.0, 30.0, 40.0, 60.0])
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-sim-") as tmp:
        rosproc.isolate_this_process(Path(tmp) / "log")
        with rosproc.ros_env(Path(tmp) / "ros_log") as env:
            f = measure(env, args.window, None)
            print(f"real time (system clock): sim {f.cpu_sim * 100:.1f} % of a core, "
                  f"gait {f.cpu_gait * 100:.1f} %", flush=True)
            best = 0.0
            for rtf in args.factors:
                f = measure(env, args.window, rtf)
                kept_pace = f.achieved >= 0.95 * rtf
                ok = kept_pace and f.watchdog_ok and f.refused == 0 and f.odom_ok
                best = max(best, f.achieved) if ok else best
                why = [] if ok else [w for w, bad in (
                    ("below 95 % of the factor", not kept_pace),
                    ("watchdog tripped: the gait fell behind", not f.watchdog_ok),
                    (f"{f.refused} commands refused", f.refused > 0),
                    (f"odometry {f.odom_error_m * 1e3:.1f} mm off the offline run",
                     not f.odom_ok)) if bad]
                print(f"sim time, real_time_factor {rtf:g}: achieved {f.achieved:.2f}x "
                      f"({'sustained' if ok else 'NOT sustained: ' + '; '.join(why)}); "
                      f"odometry {f.odom_error_m * 1e3:.1f} mm off over "
                      f"{f.odom_scale_m * 1e3:.0f} mm; sim {f.cpu_sim * 100:.0f} %, "
                      f"gait {f.cpu_gait * 100:.0f} % of a core", flush=True)
            print(f"highest sustained real-time factor: {best:.1f}x (target >= 20x)")
    return 0


if __name__ == "__main__":
    with load_reported():
        status = main()
    raise SystemExit(status)
