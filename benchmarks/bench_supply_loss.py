"""Detection time of a lost air supply: from the moment the simulated regulators lose their
supply to the WARN on /diagnostics, with the real bridge node and the compiled firmware in
simavr (real time, the profile's simulated ITV regulators). Prints the figures; asserts nothing.

    python -m benchmarks.bench_supply_loss [--runs 3] [--loss-at 8]

Each run: a fresh virtual Uno (fil_harness, `--supply-loss-at`), a fresh bridge, and a probe
that streams 0.55 MPa to all three regulators at 20 Hz (toggling one valve, so the harness
keeps stamping wall-clock reports). The loss instant is the harness's simulated time mapped to
CLOCK_MONOTONIC (`--wall`, the clock time.monotonic reads here). Reported per run: when a
reading first arrived off its band on `applied/pressures`, and when the WARN arrived, both
after the loss. The rule allows settling_time_s + 1 s off band; the rest is how fast the
readings fall out of the band plus the STATUS period and the transport.
"""

from __future__ import annotations

import argparse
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
SETPOINT_PA = 0.55e6


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=described(__doc__))
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--loss-at", type=float, default=8.0,
                        help="simulated seconds after the virtual Uno starts")
    args = parser.parse_args(argv)
    missing = fh.toolchain_missing()
    if missing:
        print(f"cannot run: {missing}", file=sys.stderr)
        return 2

    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from std_msgs.msg import Float64MultiArray, UInt8MultiArray

    from snake_control.hardware import profile as hardware_profile
    from snake_control.hardware.pressure_monitor import GRACE_S, tolerance_pa
    from snake_msgs_py.messages import (
        COMMAND_QOS,
        DIAGNOSTICS_QOS,
        pressures_to_msg,
        valves_to_msg,
    )

    def is_pressure_warn(msg: DiagnosticArray) -> bool:
        """A WARN of the pressure check (not, say, the watchdog's before the first command)."""
        status = msg.status[0]
        return bool(status.level == DiagnosticStatus.WARN
                    and "_regulator reads" in status.message)

    profile = hardware_profile.load(CONFIG / "hardware_itv2050.yaml")
    elf, harness = fh.build()
    off_band, warned = [], []
    with tempfile.TemporaryDirectory(prefix="bench-loss-") as tmp:
        rosproc.isolate_this_process(Path(tmp) / "log")
        for run in range(args.runs):
            uno = fh.FirmwareHarness(elf, harness, Path(tmp) / f"ttyUNO{run}", realtime=True,
                                     wall=True, tau_s=profile.time_constant_s,
                                     supply_loss_at_s=args.loss_at).start()
            try:
                with rosproc.ros_env(Path(tmp) / f"ros_log{run}") as env:
                    group = rosproc.ProcessGroup(env)
                    probe = rosproc.Probe(env.domain_id, "bench")
                    try:
                        group.executable(
                            "bridge", "-p", f"port:={uno.link}", "-p", "boot_wait_s:=0.0",
                            "-p", f"hardware_profile:={CONFIG / 'hardware_itv2050.yaml'}")
                        measured = probe.record("applied/pressures", Float64MultiArray,
                                                COMMAND_QOS)
                        diags = probe.record("/diagnostics", DiagnosticArray, DIAGNOSTICS_QOS)
                        vpub = probe.publisher("valve_states", UInt8MultiArray, COMMAND_QOS)
                        ppub = probe.publisher("pressure_setpoints", Float64MultiArray,
                                               COMMAND_QOS)
                        probe.wait_for_matched(vpub, timeout=60)
                        probe.wait_for_matched(ppub, timeout=60)
                        k = 0
                        deadline = time.monotonic() + args.loss_at + 60
                        while not any(is_pressure_warn(s.msg) for s in diags.snapshot()):
                            if time.monotonic() > deadline:
                                raise TimeoutError("no WARN on /diagnostics")
                            vpub.publish(valves_to_msg((k // 4 % 2, 0, 0, 0, 0, 0)))
                            ppub.publish(pressures_to_msg([SETPOINT_PA] * 3))
                            k += 1
                            time.sleep(0.05)
                        events = uno.snapshot()
                    finally:
                        probe.close()
                        group.stop_all()
            finally:
                uno.stop()
            loss_ns = int(args.loss_at * 1e9)
            t_ns, wall_ns = next((e.t_ns, e.value) for e in events
                                 if e.kind == "wall" and e.t_ns >= loss_ns)
            loss_wall = (wall_ns - (t_ns - loss_ns)) / 1e9
            band = tolerance_pa(SETPOINT_PA)
            first_off = next(s.t for s in measured.snapshot() if s.t > loss_wall
                             and any(abs(v - SETPOINT_PA) > band for v in s.msg.data))
            warn = next(s for s in diags.snapshot() if is_pressure_warn(s.msg))
            off_band.append(first_off - loss_wall)
            warned.append(warn.t - loss_wall)
            print(f"run {run + 1}: off band after {off_band[-1] * 1e3:.0f} ms, WARN after "
                  f"{warned[-1] * 1e3:.0f} ms: {warn.msg.status[0].message}", flush=True)
    allowed = profile.settling_time_s + GRACE_S
    print(f"supply loss -> WARN on /diagnostics ({args.runs} runs): median "
          f"{statistics.median(warned):.3f} s, max {max(warned):.3f} s; the rule allows "
          f"{allowed:.2f} s off band (settling_time_s {profile.settling_time_s:g} + 1 s); "
          f"the first reading off band arrived after median "
          f"{statistics.median(off_band) * 1e3:.0f} ms")
    return 0


if __name__ == "__main__":
    with load_reported():
        status = main()
    sys.exit(status)
