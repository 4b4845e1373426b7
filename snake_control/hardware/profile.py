"""The robot's hardware profile (config/hardware_*.yaml): port, pins, regulator model and ranges,
and the mapping from a pressure setpoint in pascals to the firmware's 0..65535 signal. No ROS.

Loading validates everything, so a wrong file fails at start with the key, the value and what is
allowed, not later on the robot.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from snake_control import resources
from snake_control.hardware.protocol import MONITOR_FULL_SCALE, SIGNAL_FULL_SCALE
from snake_msgs_py.contract import PA_PER_MPA, CommandError
from snake_msgs_py.robot import N_SEGMENTS, N_VALVES, REGULATOR_NAMES

DEFAULT_PROFILE = "hardware_itv2050.yaml"
#: How a user gives the bridge another profile; ends every "cannot use this file" line.
OVERRIDE_HINT = "-p hardware_profile:=FILE"
#: Uno pins that can carry a valve or a regulator: D2..D13 and A0..A5 (D14..D19); D0/D1 are UART.
USABLE_PINS = range(2, 20)
#: Uno pins with hardware PWM.
PWM_PINS = (3, 5, 6, 9, 10, 11)
STANDARD_BAUDS = (9600, 19200, 38400, 57600, 115200, 230400, 250000, 500000, 1000000)
#: Allowed regulator time constant and settling time, seconds.
MAX_TIME_CONSTANT_S = 10.0
MAX_SETTLING_TIME_S = 60.0
#: The AVR ADC: count = floor(V * ADC_STEPS / reference), at most MONITOR_FULL_SCALE.
ADC_STEPS = MONITOR_FULL_SCALE + 1


class ProfileError(ValueError):
    """A hardware profile that cannot be used; the message names the file, key and value."""


class DefaultProfileMissingError(ProfileError, resources.ResourceError):
    """The default profile is in none of the places snake_control.resources looks."""


class SetpointOutOfRangeError(CommandError):
    """A pressure setpoint the configured regulator cannot (or may not) deliver."""

    kind = "pressure_setpoints out of range"


@dataclass(frozen=True)
class HardwareProfile:
    source: str
    port: str
    baud: int
    command_rate_hz: float
    valve_pins: tuple[int, ...]
    regulator_model: str
    regulator_pins: tuple[int, ...]
    pressure_min_pa: float
    pressure_max_pa: float
    full_scale_pa: float
    signal_min_v: float
    signal_max_v: float
    monitor_min_v: float
    monitor_max_v: float
    supply_max_pa: float
    output_full_scale_v: float
    limit_max_pa: float
    #: First-order lag of the delivered pressure behind the setpoint (the virtual Uno's model).
    time_constant_s: float
    #: From a setpoint step until the reading is within the pressure monitor's band.
    settling_time_s: float
    #: The ADC reference the monitor outputs are read against (the Uno's AVCC, 5 V).
    adc_reference_v: float

    def monitor_v(self, count: int) -> float:
        """The monitor voltage a STATUS monitor count stands for (the bottom of its ADC step)."""
        return count * self.adc_reference_v / ADC_STEPS

    def monitor_pa(self, count: int) -> float:
        """The delivered pressure (Pa) a STATUS monitor count reads: monitor_range_v mapped
        linearly onto 0..full scale. Not clipped: a negative value (below the monitor's range,
        e.g. count 0) means no monitor signal, an unplugged or unpowered regulator."""
        span = self.monitor_max_v - self.monitor_min_v
        return (self.monitor_v(count) - self.monitor_min_v) / span * self.full_scale_pa

    def monitor_count(self, pressure_pa: float) -> int:
        """The count the ADC gives for `pressure_pa` (the inverse of monitor_pa, to one step)."""
        span = self.monitor_max_v - self.monitor_min_v
        volts = self.monitor_min_v + span * pressure_pa / self.full_scale_pa
        return max(0, min(MONITOR_FULL_SCALE, math.floor(volts * ADC_STEPS / self.adc_reference_v)))

    @property
    def monitor_resolution_pa(self) -> float:
        """One ADC count in pascals (ITV2050 on a 5 V Uno: 1099 Pa)."""
        span = self.monitor_max_v - self.monitor_min_v
        return self.adc_reference_v / ADC_STEPS / span * self.full_scale_pa

    @property
    def max_setpoint_pa(self) -> float:
        """The highest setpoint the bridge sends: the regulator's top or the limit, if lower."""
        return min(self.pressure_max_pa, self.limit_max_pa)

    def check_setpoints(self, pressures_pa: Sequence[float]) -> tuple[float, ...]:
        """The setpoints if each is 0 or in the regulator's range, else SetpointOutOfRangeError."""
        if len(pressures_pa) != N_SEGMENTS:
            raise SetpointOutOfRangeError(f"{len(pressures_pa)} setpoints; exactly {N_SEGMENTS}")
        for name, p in zip(REGULATOR_NAMES, pressures_pa, strict=True):
            if p == 0.0:
                continue
            if not (math.isfinite(p) and self.pressure_min_pa <= p <= self.max_setpoint_pa):
                raise SetpointOutOfRangeError(
                    f"setpoint {name} = {p:g} Pa is outside the range of the {self.regulator_model}"
                    f" profile ({self.source}): allowed 0 (vent) or {self.pressure_min_pa:g} to "
                    f"{self.max_setpoint_pa:g} Pa (regulator {self.pressure_min_pa / PA_PER_MPA:g}-"
                    f"{self.pressure_max_pa / PA_PER_MPA:g} MPa, limit "
                    f"{self.limit_max_pa / PA_PER_MPA:g} MPa)")
        return tuple(float(p) for p in pressures_pa)

    def signal_v(self, pressure_pa: float) -> float:
        """Regulator input (V) for `pressure_pa`: linear, signal_min at 0, max at full scale."""
        span = self.signal_max_v - self.signal_min_v
        return self.signal_min_v + span * pressure_pa / self.full_scale_pa

    def to_signal(self, pressure_pa: float) -> int:
        """The frame's 0..65535 signal for a setpoint already checked by check_setpoints."""
        fraction = self.signal_v(pressure_pa) / self.output_full_scale_v
        return max(0, min(SIGNAL_FULL_SCALE, round(fraction * SIGNAL_FULL_SCALE)))

    def from_signal(self, signal: int) -> float:
        """The pressure in pascals that a 0..65535 signal asks the regulator for."""
        volts = signal / SIGNAL_FULL_SCALE * self.output_full_scale_v
        span = self.signal_max_v - self.signal_min_v
        return max(0.0, (volts - self.signal_min_v) / span * self.full_scale_pa)

    @property
    def max_signal(self) -> int:
        """The highest signal the bridge sends: to_signal(max_setpoint_pa)."""
        return self.to_signal(self.max_setpoint_pa)


def default_path() -> Path:
    """config/hardware_itv2050.yaml by snake_control.resources' one rule (ResourceError if
    nowhere: a ProfileError too, so callers that catch ProfileError report it in one line)."""
    try:
        return resources.config_file(DEFAULT_PROFILE, OVERRIDE_HINT)
    except resources.ResourceError as exc:
        raise DefaultProfileMissingError(str(exc)) from None


def load(path: str | Path | None = None) -> HardwareProfile:
    """Read and validate a profile file (default: the ITV2050 profile)."""
    file = Path(path) if path else default_path()
    try:
        data = yaml.safe_load(file.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ProfileError(f"hardware profile {file}: cannot read: {exc.strerror}; "
                           f"pass another with {OVERRIDE_HINT}") from None
    except yaml.YAMLError as exc:
        problem = " ".join(str(exc).split())  # one line
        raise ProfileError(f"hardware profile {file}: not valid YAML: {problem}; "
                           f"pass another with {OVERRIDE_HINT}") from None
    return from_mapping(data, str(file))


def from_mapping(data: Any, source: str = "<mapping>") -> HardwareProfile:
    """Validate a parsed profile; ProfileError naming the key, its value and what is allowed."""
    r = _Reader(data, source)
    valve_pins = r.pins("valves.pins", N_VALVES)
    regulator_pins = r.pins("regulator.pins", N_SEGMENTS)
    if set(valve_pins) & set(regulator_pins):
        r.fail("regulator.pins", list(regulator_pins), "pins not used by valves.pins")
    for pin in regulator_pins:
        if pin not in PWM_PINS:
            r.fail("regulator.pins", list(regulator_pins), f"PWM pins {list(PWM_PINS)}")
    p_min, p_max = r.pair("regulator.pressure_range_mpa", low=0.0)
    s_min, s_max = r.pair("regulator.signal_range_v", low=0.0)
    m_min, m_max = r.pair("regulator.monitor_range_v", low=0.0)
    full_scale = r.number("regulator.full_scale_mpa", low=p_max)
    supply = r.number("regulator.supply_max_mpa", low=0.0, strict=True)
    out_fs = r.number("output_stage.full_scale_v", low=s_max)
    limit = r.number("limits.max_pressure_mpa", low=p_min)
    tau = r.number("regulator.time_constant_s", low=0.0, strict=True, high=MAX_TIME_CONSTANT_S)
    settling = r.number("regulator.settling_time_s", low=tau, high=MAX_SETTLING_TIME_S)
    adc_ref = r.number("monitor_input.adc_reference_v", low=0.0, strict=True, high=5.5)
    if m_min >= adc_ref:
        r.fail("regulator.monitor_range_v", [m_min, m_max],
               f"a low end below monitor_input.adc_reference_v ({adc_ref:g} V)")
    baud = r.value("serial.baud")
    if baud not in STANDARD_BAUDS:
        r.fail("serial.baud", baud, f"one of {list(STANDARD_BAUDS)}")
    rate = r.number("serial.command_rate_hz", low=5.0)
    port = r.value("serial.port")
    model = r.value("regulator.model")
    for key, text in (("serial.port", port), ("regulator.model", model)):
        if not isinstance(text, str) or not text:
            r.fail(key, text, "a non-empty string")
    return HardwareProfile(
        source=source, port=port, baud=int(baud), command_rate_hz=rate, valve_pins=valve_pins,
        regulator_model=model, regulator_pins=regulator_pins,
        pressure_min_pa=p_min * PA_PER_MPA, pressure_max_pa=p_max * PA_PER_MPA,
        full_scale_pa=full_scale * PA_PER_MPA, signal_min_v=s_min, signal_max_v=s_max,
        monitor_min_v=m_min, monitor_max_v=m_max, supply_max_pa=supply * PA_PER_MPA,
        output_full_scale_v=out_fs, limit_max_pa=limit * PA_PER_MPA, time_constant_s=tau,
        settling_time_s=settling, adc_reference_v=adc_ref)


class _Reader:
    """Looks up dotted keys in the parsed YAML and raises ProfileError with the file name."""

    def __init__(self, data: Any, source: str) -> None:
        if not isinstance(data, Mapping):
            raise ProfileError(f"hardware profile {source}: expected a mapping at the top, "
                               f"got {type(data).__name__}")
        self.data, self.source = data, source

    def fail(self, key: str, value: Any, allowed: str) -> None:
        raise ProfileError(f"hardware profile {self.source}: {key} = {value!r}; allowed: {allowed}")

    def value(self, key: str) -> Any:
        node: Any = self.data
        for part in key.split("."):
            if not isinstance(node, Mapping) or part not in node:
                raise ProfileError(f"hardware profile {self.source}: missing key {key}")
            node = node[part]
        return node

    def number(self, key: str, low: float, strict: bool = False,
               high: float = math.inf) -> float:
        v = self.value(key)
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        if not ok or v < low or (strict and v == low) or v > high:
            upper = f" and <= {high:g}" if math.isfinite(high) else ""
            self.fail(key, v, f"a number {'>' if strict else '>='} {low:g}{upper}")
        return float(v)

    def pair(self, key: str, low: float) -> tuple[float, float]:
        v = self.value(key)
        if (not isinstance(v, list) or len(v) != 2
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                           and math.isfinite(x) for x in v)
                or not low <= v[0] < v[1]):
            self.fail(key, v, f"[low, high] with {low:g} <= low < high")
        return float(v[0]), float(v[1])

    def pins(self, key: str, count: int) -> tuple[int, ...]:
        v = self.value(key)
        if (not isinstance(v, list) or len(v) != count or len(set(v)) != count
                or not all(isinstance(p, int) and not isinstance(p, bool) and p in USABLE_PINS
                           for p in v)):
            self.fail(key, v, f"{count} distinct Uno pins from {USABLE_PINS.start} to "
                              f"{USABLE_PINS.stop - 1} (D0/D1 are the serial port)")
        return tuple(v)
