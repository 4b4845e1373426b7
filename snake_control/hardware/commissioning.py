"""The commissioning routine (`snake-valve-check`): its options, its plan, the run of the plan
against the actuators, and the verdicts: which valve or regulator, for how long, and whether
the monitors read back what was commanded. No ROS: snake_control.nodes.valve_check is the
command line and the node that gives the routine the bridge's topics (`Actuators`).

After wiring a robot, each valve is opened alone, in the contract's order, with its segment's
regulator at the test pressure (so the right chamber visibly inflates), then each regulator is
stepped alone to the test pressure with every valve vented, and its monitor must read it back
within max(10 %, 0.02 MPa) (snake_control.hardware.pressure_monitor's band) while the other two
read zero: a swapped or unplugged regulator or monitor wire fails by name.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

from snake_control.hardware.pressure_monitor import GRACE_S, tolerance_pa
from snake_control.hardware.profile import HardwareProfile
from snake_msgs_py.command import Command
from snake_msgs_py.contract import PA_PER_MPA
from snake_msgs_py.robot import (
    N_SEGMENTS,
    N_VALVES,
    REGULATOR_NAMES,
    VALVE_NAMES,
    VALVE_OPEN,
    VALVE_VENTED,
)

#: Commands are repeated at this rate: the bridge applies only fresh ones (0.5 s).
REPEAT_HZ = 20.0
#: A bridge that accepted a command more recently than this is being driven by someone else.
BUSY_COMMAND_AGE_S = 1.0
#: How long the safe state at the end may take to be applied before the routine says so.
SAFE_CONFIRM_S = 2.0
#: After a valve's time, how much longer its command is held while the bridge has not yet
#: reported it applied (a loaded host's messages come late; a valve that never applies fails).
APPLY_WAIT_S = 2.0


class RefusedError(Exception):
    """The routine cannot (or must not) start, or must stop: the message says why."""


def check_options(pressure_mpa: float, valve_time_s: float, regulator_time_s: float | None,
                  print_period_s: float, discovery_timeout_s: float,
                  profile: HardwareProfile) -> tuple[float, float]:
    """(test pressure Pa, regulator hold s), or RefusedError naming the value and its range."""
    test_pa = pressure_mpa * PA_PER_MPA
    low, high = profile.pressure_min_pa, profile.max_setpoint_pa
    if not low <= test_pa <= high:
        raise RefusedError(f"--pressure {pressure_mpa:g} MPa; allowed {low / PA_PER_MPA:g} to "
                           f"{high / PA_PER_MPA:g} MPa ({profile.regulator_model} profile "
                           f"{profile.source})")
    hold = regulator_time_s if regulator_time_s is not None \
        else profile.settling_time_s + GRACE_S
    for name, value, lo, hi in (("--valve-time", valve_time_s, 0.1, 60.0),
                                ("--regulator-time", hold, 0.1, 60.0),
                                ("--print-period", print_period_s, 0.02, 10.0),
                                ("--discovery-timeout", discovery_timeout_s, 0.5, 600.0)):
        if not lo <= value <= hi:
            raise RefusedError(f"{name} {value:g} s; allowed {lo:g} to {hi:g} s")
    return test_pa, hold


def refusal_from_report(report: Mapping[str, str]) -> str | None:
    """Why the bridge's /diagnostics report (its key/values) forbids starting, or None: its
    link is not up, or it accepted a command from someone else less than 1 s ago."""
    link = report.get("link", "up")
    if link != "up":
        return f"refused: the bridge's link is {link} (see /diagnostics)"
    age = report.get("command age s", "never")
    if age != "never" and float(age) < BUSY_COMMAND_AGE_S:
        return (f"refused: the bridge accepted a command {float(age):.2f} s ago from another "
                "node; stop the gait (or that node) first")
    return None


@dataclass(frozen=True)
class Step:
    """One command held for `duration_s`: a valve alone (kind "valve") or a regulator alone."""

    kind: str                 # "valve" or "regulator"
    index: int                # valve index 0..5 or regulator index 0..2
    name: str                 # VALVE_NAMES[index] or REGULATOR_NAMES[index]
    valves: tuple[int, ...]
    pressures_pa: tuple[float, ...]
    duration_s: float

    def describe(self) -> str:
        """What is commanded, in one line."""
        total = N_VALVES if self.kind == "valve" else N_SEGMENTS
        regs = ", ".join(f"{n} at {p / PA_PER_MPA:.3f} MPa"
                         for n, p in zip(REGULATOR_NAMES, self.pressures_pa, strict=True) if p)
        if self.kind == "valve":
            return (f"valve {self.index + 1}/{total} {self.name}: open alone, "
                    f"{regs or 'no regulator on'}, for {self.duration_s:g} s")
        return (f"regulator {self.index + 1}/{total} {self.name}: {regs}, every valve vented, "
                f"for {self.duration_s:g} s")


def segment_of_valve(valve: int) -> int:
    """The regulator (segment index) that feeds valve `valve` (contract order)."""
    return valve // 2


def plan(test_pa: float, valve_time_s: float, regulator_time_s: float) -> list[Step]:
    """Every valve alone (its regulator at `test_pa`), then every regulator alone."""
    steps = []
    for k, name in enumerate(VALVE_NAMES):
        valves = tuple(VALVE_OPEN if j == k else VALVE_VENTED for j in range(N_VALVES))
        pressures = tuple(test_pa if s == segment_of_valve(k) else 0.0 for s in range(N_SEGMENTS))
        steps.append(Step("valve", k, name, valves, pressures, valve_time_s))
    for s, name in enumerate(REGULATOR_NAMES):
        pressures = tuple(test_pa if j == s else 0.0 for j in range(N_SEGMENTS))
        steps.append(Step("regulator", s, name, (VALVE_VENTED,) * N_VALVES, pressures,
                          regulator_time_s))
    return steps


@dataclass(frozen=True)
class Verdict:
    """Whether one regulator passed, and the line that says so."""

    regulator: str
    passed: bool
    line: str


def judge_regulator(index: int, test_pa: float, measured_pa: Sequence[float]) -> Verdict:
    """Regulator `index` commanded to `test_pa`, the others to 0: do the readings agree?"""
    name = REGULATOR_NAMES[index]
    problems = []
    own = measured_pa[index]
    if abs(own - test_pa) > tolerance_pa(test_pa):
        problems.append(f"its monitor reads {own / PA_PER_MPA:.3f} MPa for "
                        f"{test_pa / PA_PER_MPA:.3f} MPa (allowed +-"
                        f"{tolerance_pa(test_pa) / PA_PER_MPA:.3f})")
    for j, other in enumerate(REGULATOR_NAMES):
        if j != index and abs(measured_pa[j]) > tolerance_pa(0.0):
            problems.append(f"{other} reads {measured_pa[j] / PA_PER_MPA:.3f} MPa though "
                            "commanded 0 (swapped wiring?)")
    readings = ", ".join(f"{n} {p / PA_PER_MPA:.3f}"
                         for n, p in zip(REGULATOR_NAMES, measured_pa, strict=True))
    if problems:
        return Verdict(name, False, f"FAIL {name}: " + "; ".join(problems)
                       + f" (readings MPa: {readings})")
    others = ", ".join(f"{measured_pa[j] / PA_PER_MPA:.3f}"
                       for j in range(N_SEGMENTS) if j != index)
    return Verdict(name, True, f"PASS {name}: reads {own / PA_PER_MPA:.3f} MPa for "
                               f"{test_pa / PA_PER_MPA:.3f} MPa, the others {others} MPa")


def summary(results: Sequence[tuple[Step, bool]]) -> tuple[bool, str]:
    """Whether every step passed, and the routine's last line."""
    valves_ok = sum(ok for s, ok in results if s.kind == "valve")
    regs_ok = sum(ok for s, ok in results if s.kind == "regulator")
    n_valves = sum(s.kind == "valve" for s, _ in results)
    n_regs = sum(s.kind == "regulator" for s, _ in results)
    passed = valves_ok == n_valves and regs_ok == n_regs
    return passed, (f"valve_check: {'PASS' if passed else 'FAIL'}: {regs_ok} of {n_regs} "
                    f"regulators passed, {valves_ok} of {n_valves} valves applied")


class Actuators(Protocol):
    """What the routine needs of the bridge (snake_control.nodes.valve_check's node)."""

    def publish(self, cmd: Command) -> None: ...

    def readings(self) -> tuple[tuple[int, ...] | None, tuple[float, ...] | None]:
        """The newest applied valves and measured pressures (Pa), None before the first."""
        ...

    def other_command_publishers(self) -> list[str]:
        """Other nodes that publish commands (two sources would fight)."""
        ...


def _mpa(values: Sequence[float] | None) -> str:
    if values is None:
        return "none yet"
    return " ".join(f"{n.split('_')[0]} {p / PA_PER_MPA:.3f}"
                    for n, p in zip(REGULATOR_NAMES, values, strict=False)) + " MPa"


def _bits(values: Sequence[int] | None) -> str:
    return "none yet" if values is None else "".join(str(v) for v in values)


class Routine:
    """Runs the plan on the actuators, checking for other command publishers all along."""

    def __init__(self, actuators: Actuators, print_period_s: float,
                 say: Callable[[str], None]) -> None:
        self.actuators = actuators
        self.print_period_s = print_period_s
        self.say = say

    def hold(self, cmd: Command, duration_s: float,
             on_tick: Callable[[float], None] | None = None,
             until: Callable[[], bool] = lambda: True, extra_s: float = 0.0) -> None:
        """Publish `cmd` at REPEAT_HZ for `duration_s`, then on while `until()` does not hold,
        for at most `extra_s` more; `on_tick(elapsed)` at print_period."""
        start = time.monotonic()
        next_print = start + self.print_period_s
        while True:
            now = time.monotonic()
            if now - start >= duration_s and (until() or now - start >= duration_s + extra_s):
                return
            others = self.actuators.other_command_publishers()
            if others:
                raise RefusedError(f"{', '.join(others)} started publishing commands: stopping")
            self.actuators.publish(cmd)
            if on_tick is not None and now >= next_print:
                on_tick(now - start)
                next_print += self.print_period_s
            left = start + duration_s - now  # the duration's end, then the repeat rate
            time.sleep(min(1.0 / REPEAT_HZ, left) if left > 0 else 1.0 / REPEAT_HZ)

    def run_step(self, step: Step) -> bool:
        """One step; True if it passed (a valve: the bridge applied it; a regulator: judged)."""
        self.say(step.describe())
        cmd = Command(step.valves, step.pressures_pa)
        if step.kind == "regulator":
            self.hold(cmd, step.duration_s, lambda t: self.say(
                f"  t = {t:5.2f} s  measured {_mpa(self.actuators.readings()[1])}"))
        else:  # judged on what the bridge applied: wait for its report, not a wall-clock window
            self.hold(cmd, step.duration_s, until=lambda: self.actuators.readings()[0]
                      == step.valves, extra_s=APPLY_WAIT_S)
        valves, pressures = self.actuators.readings()
        if step.kind == "valve":
            ok = valves == step.valves
            seg = segment_of_valve(step.index)
            reading = "none yet" if pressures is None else \
                f"{pressures[seg] / PA_PER_MPA:.3f} MPa"
            self.say(f"  applied valves {_bits(valves)} (commanded {_bits(step.valves)}): "
                     f"{'ok' if ok else 'FAIL'}; {REGULATOR_NAMES[seg]} monitor reads {reading}")
            return ok
        if pressures is None:
            self.say(f"FAIL {step.name}: no measured pressures from the bridge")
            return False
        verdict = judge_regulator(step.index, step.pressures_pa[step.index], pressures)
        self.say(verdict.line)
        return verdict.passed

    def run(self, steps: Sequence[Step]) -> tuple[bool, str]:
        """Every step, then the safe state; whether all passed, and the summary line."""
        results = [(step, self.run_step(step)) for step in steps]
        self.safe_stop()
        return summary(results)

    def safe_stop(self) -> None:
        """Publish the safe state until the bridge applies it (at most SAFE_CONFIRM_S)."""
        safe = Command.safe()
        deadline = time.monotonic() + SAFE_CONFIRM_S
        applied = False
        while time.monotonic() < deadline:
            self.actuators.publish(safe)
            valves, _ = self.actuators.readings()
            if valves is not None and not any(valves):
                applied = True
                break
            time.sleep(1.0 / REPEAT_HZ)
        for _ in range(3):  # a last few, so the newest message the bridge holds is safe
            self.actuators.publish(safe)
            time.sleep(0.01)
        self.say("valve_check: sent the safe state (every valve vented, every setpoint 0)"
                 + ("" if applied else f"; the bridge did not confirm it within "
                    f"{SAFE_CONFIRM_S:g} s"))
