"""Robot and model parameters: Table 1 of the paper plus the choices docs/model.md pins down.

Every parameter has a unit and an allowed range, written once in `SPEC`. `load_params` reads a
YAML file (`config/robot.yaml`) and refuses, with a message naming the key, the value and what
is allowed, anything that is not a known parameter of the right shape and range.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

# The robot's structure, defined here once for the whole project (the topic contract, the serial
# protocol and the firmware's pin tables follow it): three segments of three links, one chamber
# (valve) on each side of each segment, one regulator per segment.
N_SEGMENTS = 3
LINKS_PER_SEGMENT = 3
N_LINKS = N_SEGMENTS * LINKS_PER_SEGMENT
N_JOINTS = N_LINKS - 1
N_ACTUATORS = 2 * N_SEGMENTS


class ParameterError(ValueError):
    """A parameter that is unknown, of the wrong shape or out of its allowed range."""


@dataclass(frozen=True)
class Spec:
    """Unit, meaning and allowed range of one parameter (`length` > 0 for a list)."""

    unit: str
    meaning: str
    low: float
    high: float = math.inf
    low_inclusive: bool = True
    length: int = 0

    def allowed(self) -> str:
        if math.isinf(self.high):
            rng = f"{'>=' if self.low_inclusive else '>'} {self.low:g}"
        else:
            rng = f"{'[' if self.low_inclusive else '('}{self.low:g}, {self.high:g}]"
        if self.length:
            return f"a list of {self.length} numbers, each {rng} {self.unit}".rstrip()
        return f"a number {rng} {self.unit}".rstrip()

    def check_number(self, key: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"{key} = {value!r}: allowed is {self.allowed()}")
        x = float(value)
        below = x < self.low if self.low_inclusive else x <= self.low
        if not math.isfinite(x) or below or x > self.high:
            raise ParameterError(f"{key} = {value!r}: allowed is {self.allowed()}")
        return x


SPEC: dict[str, Spec] = {
    "m_b": Spec("kg", "mass of one link", 0.0, low_inclusive=False),
    "a": Spec("m", "centroid to rear end of a link", 0.0, low_inclusive=False),
    "b": Spec("m", "centroid to front end of a link", 0.0, low_inclusive=False),
    "c": Spec("m", "half width: body axis to an actuator's line", 0.0, low_inclusive=False),
    "g": Spec("m/s^2", "gravitational acceleration", 0.0),
    "mu_tf": Spec("", "tangential Coulomb friction, moving head first", 0.0),
    "mu_tb": Spec("", "tangential Coulomb friction, moving tail first", 0.0),
    "mu_n": Spec("", "normal Coulomb friction", 0.0),
    "eta_t": Spec("N*s/m", "tangential viscous friction", 0.0),
    "eta_n": Spec("N*s/m", "normal viscous friction", 0.0),
    "v_s": Spec("m/s", "velocity scale of the smooth sign tanh(v/v_s)", 0.0, low_inclusive=False),
    "c_k": Spec("N*s/m", "actuator damping, per actuator", 0.0, length=N_ACTUATORS),
    "k_w": Spec("N*m/rad", "joint spring stiffness, per joint", 0.0, length=N_JOINTS),
    "zeta_w": Spec("N*m*s/rad", "joint damping, per joint", 0.0, length=N_JOINTS),
    "period": Spec("s", "gait period T", 0.0, low_inclusive=False),
    "shift_percent": Spec("%", "lag of each segment behind the one ahead, in % of T", 0.0, 100.0),
    "epsilon": Spec("", "smoothness of the tanh square wave", 0.0, low_inclusive=False),
    "chamber_lag": Spec("s", "chamber pneumatic lag tau", 0.0, low_inclusive=False),
    "regulator_lag": Spec("s", "regulator first-order lag", 0.0, low_inclusive=False),
    "k_A": Spec("N/MPa", "actuator force per unit gauge pressure", 0.0),
}


@dataclass(frozen=True)
class RobotParams:
    """All model parameters, in the units of `SPEC`. Defaults: Table 1 and docs/model.md."""

    m_b: float = 0.02
    a: float = 0.018
    b: float = 0.018
    c: float = 0.018
    g: float = 9.81
    mu_tf: float = 0.3
    mu_tb: float = 0.5
    mu_n: float = 0.5
    eta_t: float = 0.01
    eta_n: float = 0.05
    v_s: float = 1e-3
    c_k: tuple[float, ...] = (0.1,) * N_ACTUATORS
    k_w: tuple[float, ...] = (0.6, 0.8, 0.0, 0.6, 0.8, 0.0, 0.6, 0.8)
    zeta_w: tuple[float, ...] = (0.2, 0.2, 1000.0, 0.2, 0.2, 1000.0, 0.2, 0.2)
    period: float = 2.0
    shift_percent: float = 33.0
    epsilon: float = 2.0
    chamber_lag: float = 0.1
    regulator_lag: float = 0.2
    k_A: float = 40.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            spec = SPEC[f.name]
            value = getattr(self, f.name)
            if spec.length:
                if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") \
                        or len(value) != spec.length:
                    raise ParameterError(f"{f.name} = {value!r}: allowed is {spec.allowed()}")
                checked: Any = tuple(spec.check_number(f"{f.name}[{i}]", x)
                                     for i, x in enumerate(value))
            else:
                checked = spec.check_number(f.name, value)
            object.__setattr__(self, f.name, checked)

    @property
    def link_length(self) -> float:
        return self.a + self.b

    @property
    def link_inertia(self) -> float:
        """Rotational inertia of a link about its centroid: a uniform slender rod."""
        return self.m_b * self.link_length**2 / 12.0

    def with_reversed_friction(self) -> RobotParams:
        """The paper's simulated reverse undulation: mu_tf and mu_tb swapped."""
        return dataclasses.replace(self, mu_tf=self.mu_tb, mu_tb=self.mu_tf)

    def replace(self, **changes: Any) -> RobotParams:
        unknown = set(changes) - set(SPEC)
        if unknown:
            raise ParameterError(f"unknown parameter(s) {sorted(unknown)}; known: {sorted(SPEC)}")
        return dataclasses.replace(self, **changes)


def params_from_mapping(data: Mapping[str, Any], source: str = "parameters") -> RobotParams:
    """RobotParams from a mapping of parameter names to values; unknown keys are refused."""
    if not isinstance(data, Mapping):
        raise ParameterError(f"{source}: expected a mapping of parameter names to values, "
                             f"got {type(data).__name__}")
    unknown = sorted(set(data) - set(SPEC))
    if unknown:
        raise ParameterError(f"{source}: unknown key(s) {unknown}; known keys: {sorted(SPEC)}")
    values: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v
                              for k, v in data.items()}
    try:
        return RobotParams(**values)
    except ParameterError as err:
        raise ParameterError(f"{source}: {err}") from None


def load_params(path: str | Path | None = None) -> RobotParams:
    """Parameters from a YAML file (a mapping, optionally under a top-level `robot:` key).

    None gives the defaults (Table 1). A missing file, bad YAML or a bad value raises
    ParameterError naming the file, the key and what is allowed.
    """
    if path is None:
        return RobotParams()
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise ParameterError(f"cannot read parameter file {p}: {err.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ParameterError(f"{p}: not valid YAML: {err}") from None
    if data is None:
        data = {}
    if isinstance(data, Mapping) and set(data) == {"robot"}:
        data = data["robot"]
    return params_from_mapping(data, source=str(p))
