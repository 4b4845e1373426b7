"""Pure core, thin shell, held by a test: every module outside the ROS shell imports without ROS,
and rclpy nodes (Node subclasses) are defined only in the node modules listed.

The modules are found by walking the project's packages, so a new module is covered the day it
is added; the ROS shell is the explicit list below. Each module is imported in a fresh
interpreter in which rclpy, the message packages and every other module a ROS 2 wheel provides
cannot be imported.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from tests.support import rosproc

PACKAGES = ("snake_sim", "snake_msgs_py", "snake_control")

#: The ROS shell: modules that import rclpy or ROS messages. Everything else must not.
ROS_MODULES = frozenset({
    "snake_msgs_py.messages",
    "snake_control.nodes.actuator_status",
    "snake_control.nodes.bridge",
    "snake_control.nodes.gait",
    "snake_control.nodes.markers",
    "snake_control.nodes.parameter_docs",
    "snake_control.nodes.parameters",
    "snake_control.nodes.runtime",
    "snake_control.nodes.sim",
    "snake_control.nodes.tracker",
    "snake_control.bringup.recorder",
})

#: The modules that may define an rclpy Node subclass: the stack's nodes. A program's own node
#: (bringup, campaign, valve_check) is a ThreadedNode, which holds a node and is none.
NODE_MODULES = frozenset({
    "snake_control.nodes.runtime",
    "snake_control.nodes.bridge",
    "snake_control.nodes.gait",
    "snake_control.nodes.sim",
    "snake_control.nodes.tracker",
})

#: Top-level modules that are ROS whether or not a ROS wheel is installed to say so.
ROS_NAMES = ("rclpy", "rpyutils", "ament_index_python", "builtin_interfaces", "rcl_interfaces",
             "std_msgs", "std_srvs", "sensor_msgs", "geometry_msgs", "nav_msgs",
             "diagnostic_msgs", "visualization_msgs", "rosgraph_msgs", "lifecycle_msgs")

#: Run in the child: block ROS, then import each module given in argv; print what failed.
CHILD = r"""
import importlib, importlib.abc, importlib.metadata, json, re, sys

blocked = set(json.loads(sys.argv[1]))
for top, dists in importlib.metadata.packages_distributions().items():
    if dists and all(d.lower().startswith("ros-") for d in dists):
        blocked.add(top)  # whatever a ROS 2 wheel installs
pattern = re.compile(r"^(rcl|rmw|rosidl|ament_).*|.*_(msgs|srvs|interfaces)$")

class NoRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        top = name.partition(".")[0]
        if top in blocked or pattern.match(top):
            raise ModuleNotFoundError(f"{name} is ROS (blocked by this test)", name=name)
        return None

sys.meta_path.insert(0, NoRos())
failed = {}
for module in ["rclpy", "std_msgs.msg", *sys.argv[2:]]:
    try:
        importlib.import_module(module)
    except Exception as exc:
        failed[module] = f"{type(exc).__name__}: {exc}"
print(json.dumps(failed))
"""


#: Run in the child, with ROS: import each module given and print its own Node subclasses.
NODE_CHILD = r"""
import importlib, inspect, json, sys

sys.path.insert(0, sys.argv[1])
from rclpy.node import Node

found = {}
for module in sys.argv[2:]:
    for name, obj in vars(importlib.import_module(module)).items():
        if (inspect.isclass(obj) and issubclass(obj, Node) and obj is not Node
                and obj.__module__ == module):
            found.setdefault(module, []).append(name)
print(json.dumps(found))
"""


def project_modules(root: Path = rosproc.SOURCE_ROOT) -> list[str]:
    """Every module of the project's packages under `root`, found on disk (none imported)."""
    found = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found.append(".".join(parts))
    return found


def import_without_ros(modules: list[str]) -> dict[str, str]:
    """{module: error} for the modules that fail to import in an interpreter without ROS."""
    done = subprocess.run([sys.executable, "-c", CHILD, json.dumps(ROS_NAMES), *modules],
                          capture_output=True, text=True, timeout=300,
                          cwd=rosproc.SOURCE_ROOT, check=False)
    assert done.returncode == 0, done.stderr
    result: dict[str, str] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def test_every_module_outside_the_ros_shell_imports_without_ros() -> None:
    modules = project_modules()
    assert {"snake_sim.model", "snake_msgs_py.contract", "snake_control.gait.scheduler",
            "snake_control.hardware.protocol", "snake_control.bringup.report"} <= set(modules)
    stale = ROS_MODULES - set(modules)
    assert not stale, f"ROS_MODULES names modules that do not exist: {sorted(stale)}"
    pure = [m for m in modules if m not in ROS_MODULES]
    failed = import_without_ros([*pure, *sorted(ROS_MODULES)])
    # the block works: rclpy, a message package and every module of the shell fail
    assert {"rclpy", "std_msgs.msg"} <= set(failed), failed
    not_ros = sorted(ROS_MODULES - set(failed))
    assert not not_ros, f"{not_ros} import without ROS: take them off ROS_MODULES"
    impure = {m: failed[m] for m in pure if m in failed}
    assert not impure, ("modules outside the ROS shell need ROS (move the ROS part into "
                        f"snake_control/nodes or make the import lazy): {impure}")


def test_the_walk_finds_a_new_module(tmp_path: Path) -> None:
    """A module added anywhere in a package, at any depth, is walked (so it is checked)."""
    for rel in ("snake_control/__init__.py", "snake_control/newpart/__init__.py",
                "snake_control/newpart/core.py", "snake_sim/extra.py"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("")
    assert sorted(project_modules(tmp_path)) == ["snake_control", "snake_control.newpart",
                                                 "snake_control.newpart.core", "snake_sim.extra"]


def node_classes(modules: list[str], root: Path = rosproc.SOURCE_ROOT) -> dict[str, list[str]]:
    """{module: [its own rclpy Node subclasses]}, imported with ROS from `root`."""
    done = subprocess.run([sys.executable, "-c", NODE_CHILD, str(root), *modules],
                          capture_output=True, text=True, timeout=600,
                          cwd=rosproc.SOURCE_ROOT, check=False)
    assert done.returncode == 0, done.stderr
    result: dict[str, list[str]] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def nodes_outside(found: dict[str, list[str]]) -> dict[str, list[str]]:
    return {m: sorted(names) for m, names in found.items() if m not in NODE_MODULES}


def test_rclpy_nodes_are_defined_only_in_the_node_modules() -> None:
    found = node_classes(project_modules())
    # the check sees the stack's nodes (so it would see one elsewhere)
    assert {"snake_control.nodes.gait", "snake_control.nodes.sim"} <= set(found), found
    outside = nodes_outside(found)
    assert not outside, ("rclpy Node subclasses outside the node modules (put the logic in a "
                         f"pure module and the node in snake_control/nodes): {outside}")
    assert NODE_MODULES <= ROS_MODULES


def test_the_node_check_catches_a_node_class_in_another_module(tmp_path: Path) -> None:
    """A Node subclass, direct or through the stack's StackNode, in a module not listed."""
    (tmp_path / "probe_pkg").mkdir()
    (tmp_path / "probe_pkg" / "__init__.py").write_text("")
    (tmp_path / "probe_pkg" / "logic.py").write_text(
        "from rclpy.node import Node\n"
        "from snake_control.nodes.runtime import StackNode\n\n\n"
        "class Direct(Node):\n    pass\n\n\n"
        "class Indirect(StackNode):\n    pass\n\n\n"
        "class Plain:\n    pass\n")
    found = node_classes(["probe_pkg.logic"], root=tmp_path)
    assert nodes_outside(found) == {"probe_pkg.logic": ["Direct", "Indirect"]}
