"""snake_control.executables: every executable has its console script, its `ros2 run` launcher,
and its line in docs/ros.md (the executables table and the launcher list)."""

from __future__ import annotations

import re
from pathlib import Path

from snake_control.executables import MODULES

ROOT = Path(__file__).resolve().parents[3]


def console_scripts() -> dict[str, str]:
    """{console script: entry point} from setup.py's entry_points."""
    text = (ROOT / "setup.py").read_text(encoding="utf-8")
    return dict(re.findall(r'"([\w-]+) = ([\w.:]+)"', text))


def test_every_executable_has_a_console_script_and_a_launcher() -> None:
    scripts = console_scripts()
    by_function = {entry.rpartition(":")[2]: name for name, entry in scripts.items()
                   if entry.startswith("snake_control.executables:")}
    assert set(by_function) == set(MODULES), "console scripts against executables.MODULES"
    shim = (ROOT / "scripts/ros2run/_shim").read_text(encoding="utf-8")
    shim_map = dict(re.findall(r"(\w+)\) exe=([\w-]+) ;;", shim))
    assert shim_map == by_function
    launchers = {p.name for p in (ROOT / "scripts/ros2run").iterdir() if p.name != "_shim"}
    assert launchers == set(MODULES)
    setup = (ROOT / "setup.py").read_text(encoding="utf-8")
    listed = re.search(r"^EXECUTABLES = \[(.*)\]$", setup, re.M)
    assert listed is not None and set(re.findall(r'"(\w+)"', listed.group(1))) == set(MODULES)


def test_docs_ros_lists_every_executable() -> None:
    doc = (ROOT / "docs/ros.md").read_text(encoding="utf-8")
    scripts = {entry.rpartition(":")[2]: name for name, entry in console_scripts().items()
               if entry.startswith("snake_control.executables:")}
    flat = " ".join(doc.split())  # the launcher list wraps lines
    missing = []
    for name, script in scripts.items():
        if not re.search(rf"^\|[^|\n]*\| `{name}` \| `{script}` \|", doc, re.M):
            missing.append(f"table row for `{name}` | `{script}`")
        if f"`{name}` → `{script}`" not in flat:
            missing.append(f"launcher list: `{name}` → `{script}`")
    # the console scripts that are not executables are named as having no launcher
    others = sorted(set(console_scripts()) - set(scripts.values()))
    assert others and all(f"`{o}`" in flat for o in others), others
    assert not missing, missing
