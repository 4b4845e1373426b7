"""The virtual Uno's measured pressures: ADC resolution, settling time of the simulated
regulator, firmware size. The compiled firmware in simavr (real time) with the profile's
simulated ITV regulators; prints the figures, asserts nothing.

    python -m benchmarks.bench_regulator_sim [--profile FILE] [--hold 2.0]

Setpoint steps 0 -> 0.4 -> 0.65 -> 0.4 -> 0.65 -> 0 MPa on all three regulators, each held `--hold`
seconds, streamed at 50 Hz as the bridge does. For each step, from the instant the firmware
wrote the new duty (the harness's simulated timestamp):
  - settling: the last moment the pressure is outside the pressure monitor's band, max(10 %,
    0.02 MPa) of the setpoint (what /diagnostics allows), and outside 1 % of the step (at least
    one ADC count);
    for the delivered pressure (the harness) and for the STATUS readings (the firmware's ADC,
    converted with the profile, timed by STATUS uptime_ms);
  - the ADC resolution: a least-squares slope of delivered pressure against reading counts over
    every STATUS of the run, against the profile's one count.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path

from benchmarks import described
from benchmarks.load import load_reported
from snake_control.hardware import profile as hardware_profile
from snake_control.hardware import protocol as P  # noqa: N812 - short name for a codec used everywhere
from tests.support import firmware_harness as fh

FIRMWARE = Path(__file__).resolve().parents[1] / "firmware"
#: The last step, 0.65 MPa to vent, is the slowest into the band (0.02 MPa of 0).
STEPS_PA = (400e3, 650e3, 400e3, 650e3, 0.0)


def firmware_size() -> str:
    out = subprocess.run(["make", "-s", "-C", str(FIRMWARE), "size"], capture_output=True,
                         text=True, check=True).stdout
    return next(line for line in out.splitlines() if line.startswith("flash"))


def band_pa(setpoint: float) -> float:
    return max(0.10 * setpoint, 0.02e6)


def settle_s(times_s: list[float], values: list[float], target: float, tol: float) -> float:
    """Time of the last sample outside target +- tol (0 if none was)."""
    last = 0.0
    for t, v in zip(times_s, values, strict=True):
        if abs(v - target) > tol:
            last = t
    return last


def wait_status(client: fh.RawClient, predicate: Callable[[P.StatusFrame], bool],
                what: str) -> P.StatusFrame:
    return client.wait_frame(P.StatusFrame, predicate, 30.0, what)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=described(__doc__))
    parser.add_argument("--profile", type=Path, default=None, help="hardware profile YAML")
    parser.add_argument("--hold", type=float, default=2.0, help="seconds per setpoint")
    args = parser.parse_args(argv)
    prof = hardware_profile.load(args.profile)
    elf, harness = fh.build()
    print(f"profile {prof.source}: time constant {prof.time_constant_s:g} s, settling time "
          f"{prof.settling_time_s:g} s, monitor {prof.monitor_min_v:g}-{prof.monitor_max_v:g} V "
          f"for 0-{prof.full_scale_pa / 1e6:g} MPa, ADC reference {prof.adc_reference_v:g} V")
    print(f"firmware (make -C firmware size): {firmware_size()}")

    with tempfile.TemporaryDirectory() as tmp, fh.FirmwareHarness(
            elf, harness, Path(tmp) / "uno", realtime=True, tau_s=prof.time_constant_s,
            full_scale_pa=prof.full_scale_pa,
            monitor_v=(prof.monitor_min_v, prof.monitor_max_v)) as sim:
        client = fh.RawClient(sim.link)
        command = {"signals": (0, 0, 0)}
        stop = threading.Event()

        def stream() -> None:
            seq = 0
            while not stop.is_set():
                seq = seq % 255 + 1
                client.write(P.encode(P.CommandFrame(seq, (1,) * 6, command["signals"])))
                stop.wait(0.02)

        try:
            client.handshake()
            thread = threading.Thread(target=stream, daemon=True)
            thread.start()
            held_until = 0
            for setpoint in STEPS_PA:
                signals = (prof.to_signal(setpoint),) * 3
                command["signals"] = signals
                def applied(f: P.StatusFrame, s: tuple[int, ...] = signals,
                            after: int = held_until) -> bool:
                    return f.signals == s and f.uptime_ms > after

                start = wait_status(client, applied, "the step applied")
                held_until = start.uptime_ms + int(1000 * args.hold)

                def held(f: P.StatusFrame, until: int = held_until) -> bool:
                    return f.uptime_ms >= until

                wait_status(client, held, "the end of the hold")
            stop.set()
            thread.join(2)
        finally:
            client.close()
        events = sim.snapshot()
    statuses = [f for f in client.frames if isinstance(f, P.StatusFrame) and not f.flags]

    print(f"\n{'step (MPa)':>14} {'source':>9} {'settle to band':>15} {'settle to 1 %':>14}")
    previous, t0 = 0.0, 0
    for setpoint in STEPS_PA:
        duty = P.duty_of_signal(prof.to_signal(setpoint))
        t0 = next(e.t_ns for e in events if e.kind == "duty" and e.pin == prof.regulator_pins[0]
                  and e.value == duty and e.t_ns > t0 and e.t_ns > 1_000_000)
        t_end = t0 + int(args.hold * 1e9)
        delivered = [(e.t_ns, e.value) for e in events
                     if e.kind == "pressure" and e.pin == 0 and t0 <= e.t_ns <= t_end]
        readings = [(s.uptime_ms * 1_000_000, prof.monitor_pa(s.monitor_counts[0]))
                    for s in statuses if t0 <= s.uptime_ms * 1_000_000 <= t_end]
        step = abs(setpoint - previous)
        for name, series in (("delivered", delivered), ("reading", readings)):
            ts = [(t - t0) / 1e9 for t, _ in series]
            vs = [float(v) for _, v in series]
            band = settle_s(ts, vs, setpoint, band_pa(setpoint))
            one = settle_s(ts, vs, setpoint, max(0.01 * step, prof.monitor_resolution_pa))
            print(f"{previous / 1e6:5.2f} -> {setpoint / 1e6:4.2f} {name:>9} {band:13.3f} s"
                  f" {one:12.3f} s")
        previous = setpoint

    # Resolution: delivered pressure (at each STATUS's time) against the reading's count.
    xs, ys = [], []
    for s in statuses:
        t = s.uptime_ms * 1_000_000
        lo, hi = fh.pressure_range(events, 0, t - 1_000_000, t + 1_000_000)
        if hi - lo < prof.monitor_resolution_pa / 4:  # steady enough to time it
            xs.append(float(s.monitor_counts[0]))
            ys.append((lo + hi) / 2)
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sum(
        (x - mx) ** 2 for x in xs)
    worst = max(abs(prof.monitor_pa(int(x)) - y) for x, y in zip(xs, ys, strict=True))
    print(f"\nADC resolution: {slope:.0f} Pa per count fitted over {n} steady STATUS readings "
          f"({len(set(xs))} distinct counts); the profile's one count is "
          f"{prof.monitor_resolution_pa:.1f} Pa; largest |reading - delivered| {worst:.0f} Pa")
    return 0


if __name__ == "__main__":
    with load_reported():
        status = main()
    raise SystemExit(status)
