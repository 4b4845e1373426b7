"""The simulation node's cost at real time, and the highest real-time factor it sustains with
/clock while the gait follows it. Prints figures; asserts nothing.

    python -m benchmarks.bench_sim_node [--window 10] [--factors 1 5 10 20 30 40 60]

Real time: sim (system clock) + gait, CPU of each over the window from /proc.
Sim time: for each factor, sim (use_sim_time, real_time_factor) + gait (use_sim_time), the
achieved factor is simulated seconds of /clock per wall second over the window, and "sustained"
means at least 95 % of the factor asked for.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from tests import rosproc


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def measure(env: rosproc.RosEnv, window: float, rtf: float | None) -> tuple[float, float, float]:
    """(achieved factor, sim CPU, gait CPU as fractions of a core) for one configuration."""
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import UInt8MultiArray

    from snake_msgs_py.contract import TOPIC_APPLIED_VALVES
    from snake_msgs_py.messages import CLOCK_QOS, COMMAND_QOS

    group = rosproc.ProcessGroup(env)
    probe = rosproc.Probe(env.domain_id)
    try:
        sim_args = ["-p", "use_sim_time:=true", "-p", f"real_time_factor:={rtf}"] if rtf else []
        sim = group.executable("sim", *sim_args)
        gait = group.executable("gait", *(["-p", "use_sim_time:=true"] if rtf else []))
        applied = probe.record(TOPIC_APPLIED_VALVES, UInt8MultiArray, COMMAND_QOS)
        clock = probe.record("/clock", Clock, CLOCK_QOS) if rtf else None
        rosproc.wait_for(lambda: len({bytes(m.data) for m in applied.messages()}) >= 3, 60,
                         "the gait driving the simulation")
        c_sim, c_gait, w0 = cpu_seconds(sim.pid), cpu_seconds(gait.pid), time.monotonic()
        s0 = clock.last().clock if clock else None
        time.sleep(window)  # a measurement window, not a synchronisation
        c_sim, c_gait = cpu_seconds(sim.pid) - c_sim, cpu_seconds(gait.pid) - c_gait
        wall = time.monotonic() - w0
        achieved = 1.0
        if clock is not None and s0 is not None:
            s1 = clock.last().clock
            achieved = ((s1.sec - s0.sec) + 1e-9 * (s1.nanosec - s0.nanosec)) / wall
        return achieved, c_sim / wall, c_gait / wall
    finally:
        probe.close()
        group.stop_all()
        rosproc.shm_clean()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--window", type=float, default=10.0, help="wall seconds per figure")
    parser.add_argument("--factors", type=float, nargs="+",
                        default=[1.0, 5.0, 10.0, 20.0, 30.0, 40.0, 60.0])
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-sim-") as tmp:
        rosproc.isolate_this_process(Path(tmp) / "log")
        with rosproc.ros_env(Path(tmp) / "ros_log") as env:
            achieved, cpu_sim, cpu_gait = measure(env, args.window, None)
            print(f"real time (system clock): sim {cpu_sim * 100:.1f} % of a core, "
                  f"gait {cpu_gait * 100:.1f} %", flush=True)
            best = 0.0
            for rtf in args.factors:
                achieved, cpu_sim, cpu_gait = measure(env, args.window, rtf)
                ok = achieved >= 0.95 * rtf
                best = max(best, achieved) if ok else best
                print(f"sim time, real_time_factor {rtf:g}: achieved {achieved:.2f}x "
                      f"({'sustained' if ok else 'NOT sustained'}); sim {cpu_sim * 100:.0f} %, "
                      f"gait {cpu_gait * 100:.0f} % of a core", flush=True)
            print(f"highest sustained real-time factor: {best:.1f}x (target >= 20x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
