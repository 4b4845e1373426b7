"""The tests are laid out like the code, and a test module leans only on tests/support."""

import ast
from pathlib import Path

TESTS = Path(__file__).resolve().parents[1]
PACKAGES = ("snake_sim", "snake_control", "snake_msgs_py")
ROOMS = ("unit", "ros", "firmware", "install")


def all_test_modules() -> list[Path]:
    return sorted(TESTS.rglob("test_*.py"))


def test_every_test_module_sits_in_a_room_named_for_what_it_needs() -> None:
    misplaced = []
    for path in all_test_modules():
        parts = path.relative_to(TESTS).parts
        in_unit_package = len(parts) == 3 and parts[0] == "unit" and parts[1] in PACKAGES
        in_room = len(parts) == 2 and parts[0] in ROOMS
        if not (in_unit_package or in_room):
            misplaced.append(str(path.relative_to(TESTS)))
    assert not misplaced, f"test modules outside tests/{{{','.join(ROOMS)}}}/: {misplaced}"


def imported_modules(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
    return names


def test_no_test_module_imports_another_test_module() -> None:
    offenders = {}
    for path in all_test_modules():
        leaning = {name for name in imported_modules(path)
                   if name.startswith("tests") and not name.startswith("tests.support")
                   and name != "tests"}
        if leaning:
            offenders[str(path.relative_to(TESTS))] = sorted(leaning)
    assert not offenders, f"import from tests.support instead: {offenders}"


def test_the_import_check_sees_a_test_module_import(tmp_path: Path) -> None:
    probe = tmp_path / "test_probe.py"
    probe.write_text("from tests.ros.test_sim_node import VENT_LOG\nfrom tests.support import x\n")
    assert "tests.ros.test_sim_node" in imported_modules(probe)
