"""Robot and model parameters: Table 1 of the paper plus the choices docs/model.md pins down.

Every parameter has a unit and an allowed range, written once in `SPEC`. `load_params` reads a
YAML file (`config/robot.yaml`) and refuses, with a message naming the key, the value and what
is allowed, anything that is not a known parameter of the right shape and range.

A file may also carry `ranges:`, the physical ranges in which the real robot's values plausibly
lie (`load_ranges`). Fits keep their values inside them and sensitivity studies sample them;
the simulation itself never reads them. `write_params` writes both back as a complete file.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

# The simulated robot's structure is the robot's (snake_msgs_py.robot, the contract's counts):
# three segments of three links, one chamber (actuator, valve) on each side of each segment.
from snake_msgs_py.robot import LINKS_PER_SEGMENT as LINKS_PER_SEGMENT
from snake_msgs_py.robot import N_JOINTS as N_JOINTS
from snake_msgs_py.robot import N_LINKS as N_LINKS
from snake_msgs_py.robot import N_SEGMENTS as N_SEGMENTS
from snake_msgs_py.robot import N_VALVES

N_ACTUATORS = N_VALVES  # one actuator (chamber) per valve

#: The models (docs/model.md): `prb`, the paper's pseudo-rigid-body model, and `axial`, which
#: adds an axial (stretch) degree of freedom to every soft joint inside a segment.
MODELS: tuple[str, ...] = ("prb", "axial")
#: Most segments a simulated chain may have (the axial model; the prb model has the robot's 3).
MAX_SEGMENTS = 9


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
    integer: bool = False

    def allowed(self) -> str:
        if math.isinf(self.high):
            rng = f"{'>=' if self.low_inclusive else '>'} {self.low:g}"
        else:
            rng = f"{'[' if self.low_inclusive else '('}{self.low:g}, {self.high:g}]"
        if self.length:
            return f"a list of {self.length} numbers, each {rng} {self.unit}".rstrip()
        return f"{'an integer' if self.integer else 'a number'} {rng} {self.unit}".rstrip()

    def check_number(self, key: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"{key} = {value!r}: allowed is {self.allowed()}")
        x = float(value)
        below = x < self.low if self.low_inclusive else x <= self.low
        if not math.isfinite(x) or below or x > self.high or (self.integer and x != int(x)):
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
    "segments": Spec("", "segments of the simulated chain (prb: the robot's 3)", 1.0,
                     MAX_SEGMENTS, integer=True),
    "k_axial": Spec("N/m", "axial stiffness of a soft joint inside a segment (axial model)",
                    0.0, low_inclusive=False),
    "zeta_axial": Spec("N*s/m", "axial damping of a soft joint inside a segment (axial model)",
                       0.0),
}

#: Parameters that are not study variables: the chain's structure.
STRUCTURE_PARAMS = ("segments",)


def list_length(name: str, segments: int) -> int:
    """Entries of a list parameter for a chain of `segments` segments (3 links each): one
    per chamber (2 per segment) or one per joint (3 per segment less one)."""
    return 2 * segments if name == "c_k" else 3 * segments - 1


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
    segments: int = 3
    k_axial: float = 3.0e4
    zeta_axial: float = 30.0
    model: str = "prb"

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ParameterError(f"model = {self.model!r}: allowed is one of {', '.join(MODELS)}")
        segments = int(SPEC["segments"].check_number("segments", self.segments))
        object.__setattr__(self, "segments", segments)
        if self.model == "prb" and segments != 3:
            raise ParameterError(f"segments = {segments}: the prb model has the robot's 3 "
                                 f"segments; 1 to {MAX_SEGMENTS} need model: axial")
        for f in dataclasses.fields(self):
            if f.name in ("model", "segments"):
                continue
            spec = SPEC[f.name]
            value = getattr(self, f.name)
            if spec.length:
                spec = dataclasses.replace(spec, length=list_length(f.name, segments))
                if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") \
                        or len(value) != spec.length:
                    raise ParameterError(f"{f.name} = {value!r}: allowed is {spec.allowed()}"
                                         f" (segments = {segments})")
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

    def with_segments(self, segments: int, model: str = "axial") -> RobotParams:
        """This robot as a chain of `segments` segments under `model`: segment s keeps the
        robot's segment s's chamber dampers and joints (segments past the third repeat the
        head's), every joint between two segments the robot's first such joint."""
        n = int(SPEC["segments"].check_number("segments", segments))
        last = self.segments - 1
        robot = RobotParams()

        def joint(values: tuple[float, ...], default: tuple[float, ...], j: int) -> float:
            s, pos = divmod(j, 3)
            if pos < 2:
                return values[3 * min(s, last) + pos]
            return values[3 * min(s, last - 1) + 2] if last >= 1 else default[2]

        return dataclasses.replace(
            self, model=model, segments=n,
            c_k=tuple(self.c_k[2 * min(k // 2, last) + k % 2] for k in range(2 * n)),
            k_w=tuple(joint(self.k_w, robot.k_w, j) for j in range(3 * n - 1)),
            zeta_w=tuple(joint(self.zeta_w, robot.zeta_w, j) for j in range(3 * n - 1)))

    def replace(self, **changes: Any) -> RobotParams:
        unknown = set(changes) - set(SPEC) - {"model"}
        if unknown:
            raise ParameterError(f"unknown parameter(s) {sorted(unknown)}; known: {sorted(SPEC)}")
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class Range:
    """Physical range of one study variable; `log` samples and scales it in log10."""

    low: float
    high: float
    log: bool = False

    def as_yaml(self) -> str:
        return f"[{yaml_number(self.low)}, {yaml_number(self.high)}{', log' if self.log else ''}]"


#: List parameters vary in studies as one factor on all their entries, named `<name>_scale`.
SCALE_SUFFIX = "_scale"
LIST_PARAMS = tuple(name for name, spec in SPEC.items() if spec.length)

#: Where the physical robot's values plausibly lie; a file's `ranges:` overrides them by name.
DEFAULT_RANGES: dict[str, Range] = {
    "m_b": Range(0.015, 0.03),
    "c": Range(0.010, 0.025),
    "mu_tf": Range(0.05, 1.0),
    "mu_tb": Range(0.05, 1.0),
    "mu_n": Range(0.05, 1.0),
    "eta_t": Range(0.0, 0.1),
    "eta_n": Range(0.0, 0.5),
    "v_s": Range(1e-4, 1e-2, log=True),
    "epsilon": Range(1.0, 10.0),
    "chamber_lag": Range(0.02, 0.5),
    "regulator_lag": Range(0.05, 1.0),
    "k_A": Range(10.0, 120.0),
    "c_k_scale": Range(0.25, 4.0, log=True),
    "k_w_scale": Range(0.25, 4.0, log=True),
    "zeta_w_scale": Range(0.25, 4.0, log=True),
    "k_axial": Range(1.5e4, 8.0e4, log=True),
    "zeta_axial": Range(3.0, 300.0, log=True),
}

#: Every name a study may vary: the scalar parameters and `<list>_scale`.
STUDY_VARIABLES = tuple([name for name, spec in SPEC.items()
                         if not spec.length and name not in STRUCTURE_PARAMS]
                        + [name + SCALE_SUFFIX for name in LIST_PARAMS])


def study_value(params: RobotParams, name: str) -> float:
    """The current value of a study variable: a scalar parameter, or 1.0 for a `_scale`."""
    check_study_variable(name)
    return 1.0 if name.endswith(SCALE_SUFFIX) else float(getattr(params, name))


def with_study_values(params: RobotParams, values: Mapping[str, float]) -> RobotParams:
    """`params` with study variables set: scalars replaced, list parameters scaled."""
    changes: dict[str, Any] = {}
    for name, value in values.items():
        check_study_variable(name)
        if name.endswith(SCALE_SUFFIX):
            base = name[:-len(SCALE_SUFFIX)]
            changes[base] = tuple(float(value) * x for x in getattr(params, base))
        else:
            changes[name] = float(value)
    return params.replace(**changes)


def check_study_variable(name: str) -> None:
    if name not in STUDY_VARIABLES:
        raise ParameterError(f"unknown parameter {name!r}; allowed: {', '.join(STUDY_VARIABLES)}")


def check_study_ranges(names: Sequence[str], ranges: Mapping[str, Range], how: str) -> None:
    """Every name is a study variable with a physical range (what fits and sensitivity studies
    need); ParameterError naming the first that is not. `how`: where to give a range, with
    `{name}` for the name."""
    for name in names:
        check_study_variable(name)
        if name not in ranges:
            raise ParameterError(f"{name!r} has no physical range; give it one "
                                 + how.format(name=name))


def ranges_from_mapping(data: Any, source: str = "ranges") -> dict[str, Range]:
    """DEFAULT_RANGES overridden by `data`: name -> [low, high] or [low, high, log]."""
    if not isinstance(data, Mapping):
        raise ParameterError(f"{source}: ranges: expected a mapping of names to [low, high], "
                             f"got {type(data).__name__}")
    ranges = dict(DEFAULT_RANGES)
    for name, value in data.items():
        key = f"{source}: ranges.{name}"
        if name not in STUDY_VARIABLES:
            raise ParameterError(f"{key}: unknown parameter; allowed: {', '.join(STUDY_VARIABLES)}")
        ok = isinstance(value, list) and len(value) in (2, 3) and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
            for x in value[:2]) and (len(value) == 2 or value[2] == "log")
        if not ok or not value[0] < value[1]:
            raise ParameterError(f"{key} = {value!r}: allowed is [low, high] or "
                                 "[low, high, log] with low < high")
        low, high = float(value[0]), float(value[1])
        log = len(value) == 3
        if log and low <= 0:
            raise ParameterError(f"{key} = {value!r}: a log range needs low > 0")
        if not name.endswith(SCALE_SUFFIX):
            SPEC[name].check_number(f"{key}[0]", low)
            SPEC[name].check_number(f"{key}[1]", high)
        elif low <= 0:
            raise ParameterError(f"{key} = {value!r}: allowed is a factor range with low > 0")
        ranges[name] = Range(low, high, log)
    return ranges


def params_from_mapping(data: Mapping[str, Any], source: str = "parameters") -> RobotParams:
    """RobotParams from a mapping of parameter names to values; unknown keys are refused."""
    if not isinstance(data, Mapping):
        raise ParameterError(f"{source}: expected a mapping of parameter names to values, "
                             f"got {type(data).__name__}")
    unknown = sorted(set(data) - set(SPEC) - {"model"})
    if unknown:
        raise ParameterError(f"{source}: unknown key(s) {unknown}; known keys: "
                             f"{sorted([*SPEC, 'model'])}")
    values: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v
                              for k, v in data.items()}
    segments = values.get("segments", 3)
    if segments != 3 and isinstance(segments, int) and not isinstance(segments, bool) \
            and 1 <= segments <= MAX_SEGMENTS:
        # lists not given follow the robot's pattern for this many segments
        chain = RobotParams().with_segments(segments, str(values.get("model", "axial")))
        for name in LIST_PARAMS:
            values.setdefault(name, getattr(chain, name))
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
    if isinstance(data, Mapping) and set(data) == {"robot", "ranges"}:
        ranges_from_mapping(data["ranges"], source=str(p))  # refuse a bad file whole
    if isinstance(data, Mapping) and set(data) in ({"robot"}, {"robot", "ranges"}):
        data = data["robot"]
    return params_from_mapping(data, source=str(p))


def load_ranges(path: str | Path | None = None) -> dict[str, Range]:
    """The physical ranges of a parameter file: its `ranges:` over DEFAULT_RANGES."""
    if path is None:
        return dict(DEFAULT_RANGES)
    load_params(path)  # the same refusals as for the parameters
    data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    if isinstance(data, Mapping) and "ranges" in data and "robot" in data:
        return ranges_from_mapping(data["ranges"], source=str(path))
    return dict(DEFAULT_RANGES)


def yaml_number(x: float) -> str:
    """x exactly, in a form YAML 1.1 reads as a float (1e-05 alone would be a string)."""
    text = repr(float(x))
    mantissa, e, exponent = text.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return mantissa + (e + exponent if e else "")


def write_params(params: RobotParams, ranges: Mapping[str, Range], path: str | Path,
                 header: str = "") -> None:
    """A complete parameter file (`robot:` and `ranges:`), loadable by `load_params`."""
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    lines.append("robot:")
    lines.append(f"  model: {params.model}  # -, one of {', '.join(MODELS)} (docs/model.md)")
    for name, spec in SPEC.items():
        value = getattr(params, name)
        text = (f"[{', '.join(yaml_number(x) for x in value)}]" if spec.length
                else str(int(value)) if spec.integer else yaml_number(value))
        lines.append(f"  {name}: {text}  # {spec.unit or '-'}, {spec.meaning}")
    lines.append("ranges:")
    for name, rng in ranges.items():
        lines.append(f"  {name}: {rng.as_yaml()}")
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
