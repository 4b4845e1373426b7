"""The import graph points down: the contract's ROS-free modules at the bottom, the simulator
above them, the ROS stack on top.

    snake_control            (gait, nodes, hardware, bringup, campaign: may import any layer,
                              but the shared stack code and the campaign never import
                              bringup, a program beside them)
    snake_sim | messages     (the simulator; snake_msgs_py.messages, the one ROS adapter)
    snake_msgs_py            (robot, command, contract, waveform, directions: imports nothing
                              of the project outside itself)

Imports are read from the source with ast (every `import` and `from ... import`, function-local
ones too), so no module is imported and an arrow hidden in a function is seen as well.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("snake_msgs_py", "snake_sim", "snake_control")
#: The ROS adapter of the contract package: above the bottom, beside the simulator.
ADAPTER = "snake_msgs_py.messages"
#: Which layers each layer may import.
ALLOWED = {
    "bottom": {"bottom"},
    "adapter": {"bottom"},
    "snake_sim": {"bottom", "snake_sim"},
    "snake_control": {"bottom", "adapter", "snake_sim", "snake_control"},
}
#: Inside a layer: (importer, imported) package pairs that may not meet. The stack's launcher
#: and client serve both programs; the campaign is a program of its own.
APART = (
    ("snake_control.stack", "snake_control.bringup"),
    ("snake_control.campaign", "snake_control.bringup"),
)


def within(module: str, package: str) -> bool:
    """Whether `module` is `package` or inside it."""
    return module == package or module.startswith(package + ".")


def layer(module: str) -> str:
    """The layer a project module belongs to."""
    if module == ADAPTER or module.startswith(ADAPTER + "."):
        return "adapter"
    top = module.partition(".")[0]
    return "bottom" if top == "snake_msgs_py" else top


def project_modules(root: Path) -> dict[str, Path]:
    """{dotted name: file} of every module of the project's packages under `root`."""
    found = {}
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


def imported(module: str, path: Path, known: set[str]) -> set[str]:
    """The project modules `module` (at `path`) imports, relative imports resolved."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            for alias in node.names:  # `from pkg import module` imports pkg.module
                sub = f"{base}.{alias.name}"
                names.add(sub if sub in known else base)
    return {n for n in names if n.partition(".")[0] in PACKAGES}


def upward_imports(root: Path) -> list[str]:
    """Every arrow from a module to a layer it may not import, as 'a -> b (layer x -> y)'."""
    modules = project_modules(root)
    bad = []
    for module, path in modules.items():
        for target in sorted(imported(module, path, set(modules))):
            if layer(target) not in ALLOWED[layer(module)]:
                bad.append(f"{module} -> {target} ({layer(module)} may import only "
                           f"{', '.join(sorted(ALLOWED[layer(module)]))})")
            bad.extend(f"{module} -> {target} ({importer} may not import {banned})"
                       for importer, banned in APART
                       if within(module, importer) and within(target, banned))
    return bad


def test_every_import_points_down() -> None:
    modules = project_modules(ROOT)
    # the layers hold what they should: the check is not vacuous
    assert {"snake_msgs_py.robot", "snake_msgs_py.command", "snake_msgs_py.contract",
            "snake_msgs_py.waveform", "snake_msgs_py.directions"} <= set(modules)
    assert layer("snake_msgs_py.contract") == "bottom" and layer(ADAPTER) == "adapter"
    assert "snake_msgs_py.robot" in imported(
        "snake_sim.params", modules["snake_sim.params"], set(modules))
    assert upward_imports(ROOT) == []


def _tree(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    for package in PACKAGES:
        (root / package).mkdir(exist_ok=True)
        (root / package / "__init__.py").touch()
    return root


CLEAN = {
    "snake_msgs_py/robot.py": "N = 3\n",
    "snake_msgs_py/contract.py": "from snake_msgs_py.robot import N\n",
    "snake_msgs_py/messages.py": "import rclpy\nfrom snake_msgs_py import contract\n",
    "snake_sim/model.py": "from .params import P\nfrom snake_msgs_py.robot import N\n",
    "snake_sim/params.py": "P = 1\n",
    "snake_control/nodes/sim.py": ("from snake_sim import model\n"
                                   "from snake_msgs_py import messages\n"),
    "snake_control/cli_util.py": "def say(text): print(text)\n",
    "snake_control/stack/launcher.py": "from snake_control.cli_util import say\n",
    "snake_control/campaign/main.py": "from snake_control.stack import launcher\n",
    "snake_control/bringup/main.py": ("from snake_control.stack.launcher import say\n"
                                      "from snake_control.campaign import main\n"),
}


def test_a_clean_tree_passes(tmp_path: Path) -> None:
    assert upward_imports(_tree(tmp_path, CLEAN)) == []


def caught(tmp_path: Path, planted: dict[str, str]) -> list[str]:
    """The arrows found in CLEAN with `planted` laid over it, as 'a -> b', sorted."""
    found = upward_imports(_tree(tmp_path, {**CLEAN, **planted}))
    return sorted(line.split(" (")[0] for line in found)


def test_planted_upward_imports_are_caught(tmp_path: Path) -> None:
    """The arrows this layering forbids, each planted once (function-local and relative too)."""
    planted = {
        # the bottom leaning on the simulator: what contract.py once did
        "snake_msgs_py/contract.py": "from snake_sim.params import P\n",
        # the bottom leaning on the ROS adapter
        "snake_msgs_py/robot.py": "def f():\n    from . import messages\n",
        # the adapter leaning on the simulator
        "snake_msgs_py/messages.py": "import snake_sim.model\n",
        # the simulator leaning on the stack, hidden in a function
        "snake_sim/model.py": "def f():\n    from snake_control.nodes import sim\n",
    }
    assert caught(tmp_path, planted) == ["snake_msgs_py.contract -> snake_sim.params",
                                         "snake_msgs_py.messages -> snake_sim.model",
                                         "snake_msgs_py.robot -> snake_msgs_py.messages",
                                         "snake_sim.model -> snake_control.nodes.sim"]


def test_planted_imports_of_bringup_are_caught(tmp_path: Path) -> None:
    """The shared stack code and the campaign leaning on bringup, as they once did."""
    planted = {
        "snake_control/stack/launcher.py": "from snake_control.bringup.processes import Child\n",
        "snake_control/bringup/processes.py": "class Child: ...\n",
        # relative and function-local
        "snake_control/campaign/main.py": "def f():\n    from ..bringup import main\n",
        # bringup importing them stays allowed; so does a module merely named alike
        "snake_control/bringup_notes.py": "X = 1\n",
        "snake_control/stack/client.py": "from snake_control import bringup_notes\n",
    }
    assert caught(tmp_path, planted) == [
        "snake_control.campaign.main -> snake_control.bringup.main",
        "snake_control.stack.launcher -> snake_control.bringup.processes"]
