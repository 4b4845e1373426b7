"""Latency from a valve command published on `valve_states` to the pin change in the firmware,
with the real bridge node and the compiled firmware in simavr throttled to real time; and the
CPU the bridge uses meanwhile. Prints the figures; asserts nothing.

    python -m benchmarks.bench_bridge_latency [--count 500] [--interval 0.04]

The harness stamps each pin change with CLOCK_MONOTONIC (`--wall`), the clock time.monotonic_ns
reads here, so both ends are on one clock. 115200 baud is what the firmware sets in the
simulated UART (a 14-byte command frame takes 1.2 ms on the wire).
"""

from __future__ import annotations

import argparse
import os
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

from benchmarks import described
from benchmarks.load import load_reported
from tests.support import firmware_harness as fh
from tests.support import rosproc

CONFIG = Path(__file__).resolve().parents[1] / "config"


def cpu_seconds(pid: int) -> float:
    """utime + stime of `pid` from /proc, in seconds."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=described(__doc__))
    parser.add_argument("--count", type=int, default=500, help="commands to time")
    parser.add_argument("--interval", type=float, default=0.04,
                        help="mean seconds between commands (jittered +-25 %%)")
    args = parser.parse_args(argv)
    missing = fh.toolchain_missing()
    if missing:
        print(f"cannot run: {missing}", file=sys.stderr)
        return 2

    from std_msgs.msg import Float64MultiArray, UInt8MultiArray

    from snake_control.hardware import profile as hardware_profile
    from snake_msgs_py.messages import COMMAND_QOS, pressures_to_msg, valves_to_msg

    valve_pins = hardware_profile.load(CONFIG / "hardware_itv2050.yaml").valve_pins
    elf, harness = fh.build()
    with tempfile.TemporaryDirectory(prefix="bench-bridge-") as tmp:
        rosproc.isolate_this_process(Path(tmp) / "log")
        uno = fh.FirmwareHarness(elf, harness, Path(tmp) / "ttyUNO", realtime=True,
                                 wall=True).start()
        try:
            with rosproc.ros_env(Path(tmp) / "ros_log") as env:
                group = rosproc.ProcessGroup(env)
                probe: rosproc.Probe | None = None
                try:
                    bridge = group.executable(
                        "bridge", "-p", f"port:={uno.link}", "-p", "boot_wait_s:=0.0",
                        "-p", f"hardware_profile:={CONFIG / 'hardware_itv2050.yaml'}")
                    probe = rosproc.Probe(env.domain_id, "bench")
                    pub = probe.publisher("valve_states", UInt8MultiArray, COMMAND_QOS)
                    # Both halves of a command must be fresh, or the bridge sends the safe state.
                    pressure_pub = probe.publisher("pressure_setpoints", Float64MultiArray,
                                                   COMMAND_QOS)
                    setpoints = pressures_to_msg((4e5,) * 3)
                    probe.wait_for_matched(pub)
                    probe.wait_for_matched(pressure_pub)
                    rng = random.Random(1)
                    patterns = [tuple((p >> k) & 1 for k in range(6)) for p in range(1, 64)]
                    # Warm up: until the link is up and a pattern reaches the pins.
                    first = patterns[0]
                    deadline = time.monotonic() + 20
                    while fh.valves_now(uno.snapshot(), valve_pins) != first:
                        pressure_pub.publish(setpoints)
                        pub.publish(valves_to_msg(first))
                        time.sleep(0.05)
                        if time.monotonic() > deadline:
                            raise TimeoutError("the bridge never brought the first pattern up")
                    sent: list[tuple[int, tuple[int, ...]]] = []
                    prev = first
                    cpu0, wall0 = cpu_seconds(bridge.pid), time.monotonic()
                    sim_cpu0 = cpu_seconds(uno.pid)
                    for _ in range(args.count):
                        pattern = rng.choice([p for p in patterns if p != prev])
                        pressure_pub.publish(setpoints)
                        t = time.monotonic_ns()
                        pub.publish(valves_to_msg(pattern))
                        sent.append((t, pattern))
                        prev = pattern
                        time.sleep(args.interval * rng.uniform(0.75, 1.25))
                    time.sleep(0.2)
                    cpu = (cpu_seconds(bridge.pid) - cpu0) / (time.monotonic() - wall0)
                    sim_cpu = (cpu_seconds(uno.pid) - sim_cpu0) / (time.monotonic() - wall0)
                finally:
                    if probe is not None:
                        probe.close()
                    group.stop_all()
            events = uno.snapshot()
        finally:
            uno.stop()  # also when the run fails: no harness left behind

    # Each pin line is followed by its wall stamp; pair the valve state with it.
    changes: list[tuple[int, tuple[int, ...]]] = []
    state = [0] * 6
    index = {pin: k for k, pin in enumerate(valve_pins)}
    pending = False
    for ev in events:
        if ev.kind == "pin" and ev.pin in index:
            state[index[ev.pin]] = ev.value
            pending = True
        elif ev.kind == "wall" and pending:
            changes.append((ev.value, tuple(state)))
            pending = False
    latencies, missed, j = [], 0, 0
    for t_pub, pattern in sent:
        while j < len(changes) and (changes[j][0] < t_pub or changes[j][1] != pattern):
            j += 1
        if j == len(changes):
            missed += 1
            j = 0
            continue
        latencies.append((changes[j][0] - t_pub) / 1e6)
    latencies.sort()

    def pct(q: float) -> float:
        return latencies[min(len(latencies) - 1, int(q * len(latencies)))]

    print("bridge latency, topic publish -> firmware pin change (simavr real time, 115200 baud)")
    print(f"  commands {len(sent)}, matched {len(latencies)}, unmatched {missed}")
    print(f"  p50 {pct(0.50):.2f} ms  p90 {pct(0.90):.2f} ms  p99 {pct(0.99):.2f} ms  "
          f"max {latencies[-1]:.2f} ms  mean {statistics.fmean(latencies):.2f} ms")
    print(f"  bridge CPU {100 * cpu:.1f} % of one core at {1 / args.interval:.0f} commands/s "
          f"plus the 50 Hz stream; simavr harness {100 * sim_cpu:.1f} %")
    return 0


if __name__ == "__main__":
    with load_reported():
        status = main()
    sys.exit(status)
