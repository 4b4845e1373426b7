"""One declaration per node parameter: the docs page and the running nodes' descriptors agree
with it (snake_control.nodes.parameters)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rclpy", reason="the parameter declarations are rclpy descriptors")

from rcl_interfaces.msg import ParameterType

from snake_control.nodes import parameter_docs
from snake_control.nodes.parameters import ParameterTable
from tests.support import rosproc

PAGE = Path(__file__).resolve().parents[2] / "docs" / "parameters.md"


def test_the_parameters_page_is_generated_from_the_declarations() -> None:
    assert PAGE.read_text(encoding="utf-8") == parameter_docs.page(), (
        "docs/parameters.md differs from the nodes' declarations: regenerate it with "
        "`python -m snake_control.nodes.parameter_docs > docs/parameters.md`")


def test_the_committed_page_lists_each_declared_parameter_once_in_its_nodes_section() -> None:
    """Read back from the committed page, not from the generator: each node's section names
    exactly its declared parameters, each once, in the declared order."""
    sections = PAGE.read_text(encoding="utf-8").split("\n## ")[1:]
    by_title = {section.splitlines()[0]: section for section in sections}
    for table in parameter_docs.TABLES:
        assert table.title in by_title, (table.title, sorted(by_title))
        rows = [line for line in by_title[table.title].splitlines() if line.startswith("| `")]
        named = [row.split("`")[1] for row in rows]
        assert named == table.names(), (table.node, named)


def test_a_parameter_declared_twice_is_refused() -> None:
    table = parameter_docs.TABLES[0]
    with pytest.raises(ValueError, match="declared twice"):
        dataclasses.replace(table, specs=(*table.specs, table.specs[0]))


def _describe(probe: rosproc.Probe, node: str, names: list[str]) -> list[Any]:
    from rcl_interfaces.srv import DescribeParameters, ListParameters

    # the first answer can wait for the node's start (the simulation compiles its model first)
    listed = probe.call(f"/{node}/list_parameters", ListParameters,
                        ListParameters.Request(depth=0), timeout=120).result.names
    assert set(names) <= set(listed), (node, sorted(set(names) - set(listed)))
    return list(probe.call(f"/{node}/describe_parameters", DescribeParameters,
                           DescribeParameters.Request(names=names)).descriptors)


def _check(table: ParameterTable, got: list[Any], bounds: dict[str, tuple[float, float]]) -> None:
    for spec, d in zip(table.specs, got, strict=True):
        assert d.name == spec.name, (table.node, spec.name, d.name)  # issue: names were empty
        if spec.rclpy_declares:
            continue
        want = spec.descriptor(with_range=True, low=bounds.get(spec.name, (None, None))[0],
                               high=bounds.get(spec.name, (None, None))[1])
        assert d.type == want.type == spec.type_id, spec.name
        assert d.read_only == spec.read_only, spec.name
        assert d.description == spec.meaning, spec.name
        ranges = {ParameterType.PARAMETER_DOUBLE: "floating_point_range",
                  ParameterType.PARAMETER_INTEGER: "integer_range"}.get(d.type)
        if ranges is not None:
            got_range = [(r.from_value, r.to_value) for r in getattr(d, ranges)]
            assert got_range == [(r.from_value, r.to_value) for r in getattr(want, ranges)], \
                (spec.name, got_range)
            if spec.low is not None:
                assert got_range, f"{table.node}: {spec.name} reports no range"


@pytest.mark.ros
def test_running_nodes_describe_every_parameter_by_name(tmp_path: Path, procs, probe) -> None:
    from snake_control.nodes import bridge, gait, sim

    procs.executable("gait", "-p", "max_pressure:=0.6", "-p", "autostart:=false")
    procs.executable("sim")
    procs.executable("bridge", "-p", f"port:={tmp_path / 'no-such-tty'}",
                     "-p", "boot_wait_s:=0.0")
    _check(gait.PARAMETERS, _describe(probe, "gait", gait.PARAMETERS.names()),
           {"pressure": (0.0, 0.6)})  # the upper bound is max_pressure, read at start
    _check(sim.PARAMETERS, _describe(probe, "sim", sim.PARAMETERS.names()), {})
    _check(bridge.PARAMETERS, _describe(probe, "bridge", bridge.PARAMETERS.names()), {})
    assert probe.get_parameters("/gait", ["max_pressure", "pressure"]) == {
        "max_pressure": 0.6, "pressure": 0.55}
