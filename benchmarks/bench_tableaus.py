"""The integrators' accuracy by method (snake_sim.tableaus) and step; prints a table.

Every case of the accuracy targets against a tight-tolerance solve (LSODA at rtol 1e-8, the
valve drive piece by piece between its switches), 20 s:
- prb (`tests/unit/snake_sim/test_accuracy.py`'s cases): the tanh drive (20 N) and the valve
  drive (0.55 MPa) in every direction. Target: speed within 0.5 % (0.025 mm/s below 5 mm/s),
  centre of mass within 1 mm.
- axial (`benchmarks/bench_axial.py` section 3's cases): the same six, and peristalsis (one
  actuator, T = 4 s, both scales' directions; the three-segment robot, T = 2 s). Target: speed
  within 0.5 %.
For each method and step: the worst speed error (%, with its case) and the worst centre-of-mass
error (mm). The references take most of the time (a minute or so each); `--cache DIR` keeps
them between runs (npz files, keyed by the case).

Run: python -m benchmarks.bench_tableaus --model prb|axial [--tableaus A,B] [--steps-ms 1,2]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from benchmarks import described
from benchmarks.load import load_reported, mark
from snake_msgs_py.directions import SIM_DIRECTIONS
from snake_sim import axial_reference, reference
from snake_sim.params import RobotParams
from snake_sim.simulate import Result, run_tanh, run_valves
from snake_sim.tableaus import TABLEAUS, W_METHODS

DURATION_S, AMPLITUDE_N, PRESSURE_MPA = 20.0, 20.0, 0.55
#: The drives' levels (N, MPa) of a run: the targets' unless told otherwise.
LEVELS = {"tanh": AMPLITUDE_N, "valves": PRESSURE_MPA}
AXIAL = RobotParams(model="axial")
ONE_ACTUATOR = AXIAL.with_segments(1).replace(period=4.0)
# (label, drive, direction, mode, params)
Case = tuple[str, str, str, str, RobotParams]


def cases(model: str, changes: dict[str, float]) -> list[Case]:
    """The cases of `model`, its parameters changed by `changes` (name: value)."""
    params = (AXIAL if model == "axial" else RobotParams()).replace(**changes)
    out: list[Case] = [(f"{drive} {d}", drive, d, "undulation", params)
                       for drive in ("tanh", "valves") for d in SIM_DIRECTIONS]
    if model == "axial":
        one = ONE_ACTUATOR.replace(**changes)
        out += [(f"peristaltic S=1 {d}", "valves", d, "peristaltic", one)
                for d in ("forward", "reverse-friction")]
        out.append(("peristaltic S=3 forward", "valves", "forward", "peristaltic", params))
    return out


def reference_of(case: Case, cache: Path | None, changes: dict[str, float]) -> Result:
    label, drive, direction, mode, params = case
    level = LEVELS[drive]
    changed = "".join(f"-{k}={v:g}" for k, v in sorted(changes.items()))
    name = f"{params.model}-{label.replace(' ', '_')}-{level:g}{changed}.npz"
    path = cache / name if cache else None
    if path is not None and path.exists():
        run = ours(case, None, None)  # the Result's times, parameters and info
        return Result(run.t, np.load(path)["q"], run.params, run.info)
    ref: Result
    if drive == "tanh" and params.model == "axial":
        ref = axial_reference.reference_tanh(level, DURATION_S, direction, params,
                                             method="LSODA")
    elif drive == "tanh":
        ref = reference.reference_tanh(level, DURATION_S, direction, params, method="LSODA")
    elif params.model == "axial":
        ref = axial_reference.reference_valves(level, DURATION_S, direction, params, mode,
                                               method="LSODA")
    else:
        ref = reference.reference_valves(level, DURATION_S, direction, params, method="LSODA")
    if path is not None:
        np.savez(path, q=ref.q)
    return ref


def ours(case: Case, dt: float | None, tableau: str | None) -> Result:
    _, drive, direction, mode, params = case
    if drive == "tanh":
        return run_tanh(LEVELS["tanh"], DURATION_S, direction, params, dt, tableau)
    return run_valves(LEVELS["valves"], DURATION_S, direction, params, dt, mode, tableau)


def errors(run: Result, ref: Result) -> tuple[float, float, float]:
    """(speed error in %, in m/s, largest centre-of-mass distance in m)."""
    r = ref.speed_m_s
    com = float(np.linalg.norm(run.com - ref.com, axis=1).max())
    return (run.speed_m_s / r - 1.0) * 100.0, run.speed_m_s - r, com


def within(speed_err: float, ref_speed: float, model: str) -> bool:
    """The speed target: 0.5 % (the prb model: 0.025 mm/s below 5 mm/s)."""
    small = model == "prb" and abs(ref_speed) < 5e-3
    return abs(speed_err) <= (2.5e-5 if small else 0.005 * abs(ref_speed))


def main() -> None:
    parser = argparse.ArgumentParser(description=described(__doc__))
    parser.add_argument("--model", choices=("prb", "axial"), default="prb")
    parser.add_argument("--tableaus", default=",".join(TABLEAUS))
    parser.add_argument("--steps-ms", default=None,
                        help="steps in ms, each dividing 10 ms (prb: 1,1.25,2; axial: 0.5,1,2)")
    parser.add_argument("--cache", type=Path, default=None)
    parser.add_argument("--verbose", action="store_true", help="every case's error")
    parser.add_argument("--amplitude", type=float, default=AMPLITUDE_N, help="tanh drive (N)")
    parser.add_argument("--pressure", type=float, default=PRESSURE_MPA, help="valves (MPa)")
    parser.add_argument("--cases", default="", help="only the cases whose label has this text")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="a robot parameter changed from config/robot.yaml's (repeatable)")
    args = parser.parse_args()
    LEVELS.update(tanh=args.amplitude, valves=args.pressure)
    steps = args.steps_ms or ("1,1.25,2" if args.model == "prb" else "0.5,1,2")
    dts = [float(s) * 1e-3 for s in steps.split(",")]
    names = args.tableaus.split(",")
    if args.cache:
        args.cache.mkdir(parents=True, exist_ok=True)
    with load_reported():
        changes = {k: float(v) for k, v in (item.split("=", 1) for item in args.set)}
        all_cases = [c for c in cases(args.model, changes) if args.cases in c[0]]
        start = time.process_time()
        refs = [reference_of(c, args.cache, changes) for c in all_cases]
        print(f"references: {time.process_time() - start:.0f} s CPU{mark()}", flush=True)
        print(f"model {args.model} {changes or ''}, tanh {LEVELS['tanh']:g} N, valves "
              f"{LEVELS['valves']:g} MPa, 20 s, against LSODA rtol 1e-8: worst speed error "
              "(case), worst centre of mass, cases within the speed target")
        print("| method | W-method | step (ms) | worst speed error | case | worst CoM (mm) | "
              "speed within 0.5 % |")
        print("| --- | --- | --- | --- | --- | --- | --- |")
        for name in names:
            for dt in dts:
                worst: tuple[float, str] = (0.0, "")
                worst_com, ok = 0.0, 0
                for case, ref in zip(all_cases, refs, strict=True):
                    try:
                        pct, diff, com = errors(ours(case, dt, name), ref)
                    except (FloatingPointError, ValueError) as exc:
                        pct, diff, com = float("inf"), float("inf"), float("inf")
                        print(f"   {name} {dt * 1e3:g} ms {case[0]}: {exc}")
                    if not np.isfinite(pct):
                        pct, diff, com = float("inf"), float("inf"), float("inf")
                    ok += within(diff, ref.speed_m_s, args.model)
                    if abs(pct) >= abs(worst[0]):
                        worst = (pct, case[0])
                    worst_com = max(worst_com, com)
                    if args.verbose:
                        print(f"   {name} {dt * 1e3:g} ms {case[0]:28s} {pct:+8.3f} % "
                              f"{com * 1e3:8.3f} mm")
                w = "yes" if name in W_METHODS else "no"
                print(f"| {name} | {w} | {dt * 1e3:.4g} | {worst[0]:+.3f} % | {worst[1]} | "
                      f"{worst_com * 1e3:.3f} | {ok}/{len(all_cases)} |", flush=True)


if __name__ == "__main__":
    main()
