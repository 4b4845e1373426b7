"""The campaign's protocol file (config/campaign_paper.yaml) and its checks. No ROS import.

Every value is checked before anything starts: an unknown key, an empty list, a pressure above
`max_pressure`, a trial too short for the speed metric. `ConfigError` carries one line naming the
key, the value and what is allowed.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from snake_control.gait.scheduler import PERIOD_RANGE_S
from snake_msgs_py.directions import GAIT_DIRECTIONS
from snake_msgs_py.waveform import MODES
from snake_sim.metrics import WARMUP_PERIODS
from snake_sim.simulate import SAMPLE_DT

#: The regulators' limit (MPa): max_pressure may not be set above it (the gait's rule).
REGULATOR_LIMIT_MPA = 0.9
#: The simulation node's allowed real_time_factor.
RTF_RANGE = (0.1, 1000.0)
MAX_TRIALS = 1000
MAX_DURATION_S = 3600.0
#: A ROS topic name: absolute or relative, letters, digits, _ and /.
_TOPIC = re.compile(r"^~?/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")


class ConfigError(ValueError):
    """A protocol value that is not allowed; the message names the key, value and range."""


@dataclass(frozen=True)
class CampaignConfig:
    """What a campaign runs: every direction x pressure, `trials` times, `duration_s` each."""

    pressures_MPa: tuple[float, ...] = (0.40, 0.45, 0.50, 0.55, 0.60, 0.65)
    directions: tuple[str, ...] = GAIT_DIRECTIONS
    trials: int = 3
    duration_s: float = 60.0
    period: float = 2.0
    shift_percent: int = 33
    max_pressure: float = 0.65
    real_time_factor: float = 100.0
    robot_params: str = ""
    tracker_topic: str = ""
    mode: str = "undulation"
    source: str = field(default="", compare=False)

    @property
    def n_trials(self) -> int:
        return len(self.directions) * len(self.pressures_MPa) * self.trials

    def as_dict(self) -> dict[str, Any]:
        """The protocol as the YAML keys (what --resume compares)."""
        return {"pressures_MPa": list(self.pressures_MPa), "directions": list(self.directions),
                "trials": self.trials, "duration_s": self.duration_s, "period": self.period,
                "shift_percent": self.shift_percent, "max_pressure": self.max_pressure,
                "real_time_factor": self.real_time_factor, "robot_params": self.robot_params,
                "tracker_topic": self.tracker_topic, "mode": self.mode}


KEYS = tuple(CampaignConfig().as_dict())


#: Simulation steps the campaign picks from: the largest whose grid holds every gait edge.
SIM_STEPS_S = (0.02, 0.01, 0.005, 0.004, 0.002, 0.001)


def sim_step_s(period: float, shift_percent: int) -> float:
    """The simulation's step_s for this gait: the largest of SIM_STEPS_S that divides the half
    period and the segments' lag (shift_percent of the period), so that every valve edge falls
    on a tick and the commands for it are applied at the exact time (0.001 s otherwise)."""
    spans = (period / 2.0, period * shift_percent / 100.0)
    for step in SIM_STEPS_S:
        if all(abs(x / step - round(x / step)) < 1e-6 for x in spans):
            return step
    return SIM_STEPS_S[-1]


def _number(key: str, value: Any, low: float, high: float, allowed: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or not low <= value <= high:
        raise ConfigError(f"{key} = {value!r}: allowed is {allowed}")
    return float(value)


def _integer(key: str, value: Any, low: int, high: int, unit: str = "") -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError(f"{key} = {value!r}: allowed is an integer {low} to {high}{unit}")
    return int(value)


def _list(key: str, value: Any) -> list[Any]:
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{key} = {value!r}: allowed is a non-empty list")
    return value


def config_from_mapping(data: Any, source: str = "campaign config") -> CampaignConfig:
    """Check every key and value of a parsed protocol file; ConfigError at the first bad one."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: the file holds {type(data).__name__} {data!r}; allowed is "
                          f"a mapping of the keys {', '.join(KEYS)}")
    unknown = [k for k in data if k not in KEYS]
    if unknown:
        raise ConfigError(f"unknown key {unknown[0]!r} = {data[unknown[0]]!r}; allowed keys: "
                          + ", ".join(KEYS))
    d = {**CampaignConfig().as_dict(), **data}
    max_p = _number("max_pressure", d["max_pressure"], 0.0, REGULATOR_LIMIT_MPA,
                    f"a number above 0 and at most {REGULATOR_LIMIT_MPA:g} MPa")
    if max_p <= 0.0:
        raise ConfigError(f"max_pressure = {d['max_pressure']!r}: allowed is a number above 0 "
                          f"and at most {REGULATOR_LIMIT_MPA:g} MPa")
    pressures = []
    for p in _list("pressures_MPa", d["pressures_MPa"]):
        x = _number("pressures_MPa", p, 0.0, max_p,
                    f"numbers above 0 and at most max_pressure = {max_p:g} MPa")
        if x <= 0.0:
            raise ConfigError(f"pressures_MPa = {p!r}: allowed is numbers above 0 and at most "
                              f"max_pressure = {max_p:g} MPa")
        if x in pressures:
            raise ConfigError(f"pressures_MPa = {p!r} is listed twice: allowed is each once")
        pressures.append(x)
    directions = []
    for direction in _list("directions", d["directions"]):
        if direction not in GAIT_DIRECTIONS:
            raise ConfigError(f"directions = {direction!r}: allowed is "
                              + " or ".join(GAIT_DIRECTIONS))
        if direction in directions:
            raise ConfigError(f"directions = {direction!r} is listed twice: allowed is each once")
        directions.append(str(direction))
    trials = _integer("trials", d["trials"], 1, MAX_TRIALS)
    low, high = PERIOD_RANGE_S
    period = _number("period", d["period"], low, high, f"a number {low:g} to {high:g} s")
    shift = _integer("shift_percent", d["shift_percent"], 0, 100, " %")
    shortest = (WARMUP_PERIODS + 1) * period
    duration = _number("duration_s", d["duration_s"], shortest, MAX_DURATION_S,
                       f"a number {shortest:g} to {MAX_DURATION_S:g} s ({WARMUP_PERIODS} "
                       f"periods of warm-up plus one whole period at period = {period:g} s)")
    if abs(round(duration / SAMPLE_DT) * SAMPLE_DT - duration) > 1e-9:
        raise ConfigError(f"duration_s = {d['duration_s']!r}: allowed is a multiple of "
                          f"{SAMPLE_DT:g} s (the model's 100 Hz samples)")
    low, high = RTF_RANGE
    rtf = _number("real_time_factor", d["real_time_factor"], low, high,
                  f"a number {low:g} to {high:g}")
    robot_params = d["robot_params"]
    if not isinstance(robot_params, str):
        raise ConfigError(f"robot_params = {robot_params!r}: allowed is a path to a robot YAML, "
                          "or empty for Table 1")
    if robot_params and not Path(robot_params).is_file():
        raise ConfigError(f"robot_params = {robot_params!r}: no such file; allowed is a path to "
                          "a robot YAML, or empty for Table 1")
    tracker = d["tracker_topic"]
    if not isinstance(tracker, str) or (tracker and not _TOPIC.match(tracker)):
        raise ConfigError(f"tracker_topic = {tracker!r}: allowed is a ROS topic name (letters, "
                          "digits, _ and /) or empty for none")
    if d["mode"] not in MODES:
        raise ConfigError(f"mode = {d['mode']!r}: allowed is one of {', '.join(MODES)} (the "
                          "gait's; peristaltic: both chambers of a segment together)")
    return CampaignConfig(tuple(pressures), tuple(directions), trials, duration, period, shift,
                          max_p, rtf, robot_params, tracker, str(d["mode"]), source)


def load_config(path: str | Path) -> CampaignConfig:
    """Read and check a protocol file; ConfigError (one line) if it is missing or malformed."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"--config {p}: cannot read it ({exc.strerror})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else "malformed"
        raise ConfigError(f"--config {p}: not YAML ({first})") from None
    try:
        return config_from_mapping(data, str(p))
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None
