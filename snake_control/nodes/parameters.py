"""One declaration per parameter: what rclpy declares and what docs/parameters.md shows.

Each node lists its parameters once, as a `ParameterTable` of `ParamSpec`s (name, type, unit,
default, allowed values, read-only, meaning). `declare()` turns the table into rclpy parameters
with full descriptors (name set, ranges, read-only), and `markdown()` into the node's section of
docs/parameters.md (snake_control.nodes.parameter_docs writes the page; a test keeps it equal).

A range is enforced in one of two ways, per parameter. By rclpy (`node_checks=False`): the stored
descriptor carries the range, and rclpy refuses a value outside it. By the node
(`node_checks=True`): the stored descriptor carries no range, so a value outside it reaches the
node's own on-set check, whose refusal names the value, its unit and the range (rclpy's names no
unit); `describe_parameter` still reports the range (`described()`), for tools.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.exceptions import ParameterException
from rclpy.node import Node

from snake_control.nodes.runtime import StartupError

Value = bool | int | float | str

_TYPES: dict[type, tuple[int, str]] = {
    bool: (ParameterType.PARAMETER_BOOL, "bool"),
    int: (ParameterType.PARAMETER_INTEGER, "integer"),
    float: (ParameterType.PARAMETER_DOUBLE, "double"),
    str: (ParameterType.PARAMETER_STRING, "string"),
}


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of one node, declared once."""

    name: str
    default: Value
    meaning: str
    unit: str = ""
    #: Closed range [low, high] of a number (the descriptor's range).
    low: float | None = None
    high: float | None = None
    #: The values a string may take.
    choices: tuple[str, ...] = ()
    #: How the docs state the allowed values, where the range alone does not say it.
    allowed: str = ""
    #: How the docs state the default, where the value alone does not say it.
    default_text: str = ""
    read_only: bool = False
    #: The node checks the range itself (see the module docstring); else rclpy does.
    node_checks: bool = False
    #: Declared by rclpy itself (use_sim_time): documented here, not declared again.
    rclpy_declares: bool = False

    def __post_init__(self) -> None:
        if type(self.default) not in _TYPES:
            raise TypeError(f"{self.name}: default {self.default!r} is not bool/int/float/str")
        if (self.low is None) != (self.high is None):
            raise ValueError(f"{self.name}: give both ends of the range or neither")

    @property
    def type_id(self) -> int:
        return _TYPES[type(self.default)][0]

    @property
    def type_name(self) -> str:
        return _TYPES[type(self.default)][1]

    def descriptor(self, *, with_range: bool | None = None, low: float | None = None,
                   high: float | None = None) -> ParameterDescriptor:
        """The full descriptor. `with_range` defaults to what rclpy stores (see node_checks);
        `low`/`high` replace the declared range (a bound known only at start)."""
        if with_range is None:
            with_range = not self.node_checks
        out = ParameterDescriptor(name=self.name, type=self.type_id, description=self.meaning,
                                  read_only=self.read_only,
                                  additional_constraints=self.constraints())
        lo = self.low if low is None else low
        hi = self.high if high is None else high
        if with_range and lo is not None and hi is not None:
            if self.type_id == ParameterType.PARAMETER_DOUBLE:
                out.floating_point_range = [FloatingPointRange(
                    from_value=float(lo), to_value=float(hi), step=0.0)]
            elif self.type_id == ParameterType.PARAMETER_INTEGER:
                out.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        return out

    def constraints(self) -> str:
        """The allowed values in words (the descriptor's additional_constraints)."""
        return f"allowed: {self.allowed_text()}" if self.allowed_text() else ""

    def allowed_text(self) -> str:
        if self.allowed:
            return self.allowed
        if self.choices:
            return ", ".join(self.choices)
        if self.low is not None and self.high is not None:
            unit = f" {self.unit}" if self.unit else ""
            return f"{_number(self.low)} to {_number(self.high)}{unit}"
        return "true, false" if isinstance(self.default, bool) else ""

    def default_markdown(self) -> str:
        if self.default_text:
            return self.default_text
        if isinstance(self.default, bool):
            return "true" if self.default else "false"
        if isinstance(self.default, str):
            return f"`{self.default}`" if self.default else '`""`'
        return repr(self.default)


def _number(x: float) -> str:
    return str(int(x)) if math.isfinite(x) and x == int(x) else f"{x:g}"


@dataclass(frozen=True)
class ParameterTable:
    """A node's parameters and what the docs say around their table."""

    node: str
    title: str
    intro: str
    specs: tuple[ParamSpec, ...]
    notes: str = ""
    _by_name: dict[str, ParamSpec] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        by_name = {s.name: s for s in self.specs}
        if len(by_name) != len(self.specs):
            raise ValueError(f"{self.node}: a parameter is declared twice")
        object.__setattr__(self, "_by_name", by_name)

    def __getitem__(self, name: str) -> ParamSpec:
        return self._by_name[name]

    def names(self) -> list[str]:
        return [s.name for s in self.specs]

    def help_text(self, prog: str) -> str:
        """What `prog --help` prints: how to pass parameters, and each one in a line."""
        lines = [f"usage: {prog} [--ros-args [-p NAME:=VALUE ...] [--params-file FILE]]", "",
                 f"{self.title}:"]
        for s in self.specs:
            kind = f"{s.type_name}, {s.unit}" if s.unit else s.type_name
            allowed = f"; allowed {s.allowed_text()}" if s.allowed_text() else ""
            lines.append(f"  {s.name} ({kind}, default {s.default_markdown().strip('`')}"
                         f"{allowed}): {s.meaning}")
        lines += ["", "docs/parameters.md has the same table; docs/ros.md, the node's topics."]
        return "\n".join(lines) + "\n"

    def markdown(self) -> str:
        """This node's section of docs/parameters.md."""
        rows = ["| parameter | type, unit | default | allowed | at run time | meaning |",
                "|---|---|---|---|---|---|"]
        for s in self.specs:
            kind = f"{s.type_name}, {s.unit}" if s.unit else s.type_name
            when = "read-only" if s.read_only else "settable"
            rows.append(f"| `{s.name}` | {kind} | {s.default_markdown()} | "
                        f"{s.allowed_text()} | {when} | {s.meaning} |")
        parts = [f"## {self.title}", self.intro.strip(), "\n".join(rows)]
        if self.notes:
            parts.append(self.notes.strip())
        return "\n\n".join(parts) + "\n"


def declare(node: Node, table: ParameterTable) -> dict[str, Any]:
    """Declare every parameter of `table` on `node`; their values after overrides, by name.

    A value that the stored descriptor refuses (a wrong type, such as `-p pressure:=1` for a
    double, or outside an rclpy-enforced range) raises StartupError naming the node and rclpy's
    reason, so every node refuses to start the same way.
    """
    own = [s for s in table.specs if not s.rclpy_declares]
    try:
        params = node.declare_parameters("", [(s.name, s.default, s.descriptor()) for s in own])
    except ParameterException as exc:  # InvalidParameterValueException is one too
        raise StartupError(f"{node.get_name()}: {exc}") from None
    values = {s.name: p.value for s, p in zip(own, params, strict=True)}
    for s in table.specs:
        if s.rclpy_declares:
            values[s.name] = node.get_parameter(s.name).value
    return values


def described(node: Node, table: ParameterTable, names: Sequence[str],
              bounds: dict[str, tuple[float, float]] | None = None) -> list[ParameterDescriptor]:
    """Descriptors for describe_parameters: the declared ones, with the ranges the node checks
    itself added (`bounds` replaces a declared range known only at start)."""
    out = []
    for name in names:
        stored = Node.describe_parameter(node, name)
        spec = table._by_name.get(name)
        if spec is None or not spec.node_checks or spec.rclpy_declares:
            out.append(stored)
            continue
        low, high = (bounds or {}).get(name, (None, None))
        out.append(spec.descriptor(with_range=True, low=low, high=high))
    return out
