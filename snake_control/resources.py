"""Where the package's installed files are: config/*.yaml and the firmware ELF. No ROS.

One rule for every node and script, so that bringup, the bridge and the simulation node never
disagree about which file they read:

1. the ament index, when AMENT_PREFIX_PATH is set: the first prefix on it that registers
   snake_control (`colcon build`, or `pip install` with the venv on the path) gives
   PREFIX/share/snake_control/...;
2. else the install prefix of this interpreter, `sys.prefix/share/snake_control/...` (what a
   non-editable `pip install .` lays out in a venv);
3. else the source tree this module sits in (a checkout used without installing).

When this module runs from a source checkout (the directory above it holds setup.py), the
checkout's own files come first: the code and the files it reads then always come from the same
place, and editing config/ in a checkout takes effect without reinstalling.

A file found nowhere is a ResourceError whose one line names every path tried and how to give
another (the caller says how: a parameter or an option).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

PACKAGE = "snake_control"
#: The checkout (or site-packages, for an installed copy) this module belongs to.
_ABOVE = Path(__file__).resolve().parents[1]
#: The firmware image as `make -C firmware` builds it, and where an install ships it.
FIRMWARE_BUILD = Path("firmware") / "build" / "snake_firmware.elf"
FIRMWARE_SHARE = Path("firmware") / "snake_firmware.elf"


class ResourceError(Exception):
    """An installed file that is not where it should be; one line, naming the paths tried."""


def source_root() -> Path | None:
    """The source checkout this module runs from, or None for an installed copy."""
    return _ABOVE if (_ABOVE / "setup.py").is_file() and (_ABOVE / "config").is_dir() else None


def ament_share_dirs(ament_prefix_path: str | None = None) -> list[Path]:
    """PREFIX/share/snake_control for each prefix on AMENT_PREFIX_PATH that registers the package.

    The ament index is a marker file per package, share/ament_index/resource_index/packages/NAME:
    reading it needs no ROS import.
    """
    value = os.environ.get("AMENT_PREFIX_PATH", "") if ament_prefix_path is None \
        else ament_prefix_path
    dirs = []
    for prefix in (p for p in value.split(os.pathsep) if p):
        marker = Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
        if marker.is_file():
            dirs.append(Path(prefix) / "share" / PACKAGE)
    return dirs


def share_dirs() -> list[Path]:
    """Where installed files are looked for, first match wins (see the module docstring).

    Each entry is a directory laid out like share/snake_control (config/, firmware/).
    """
    installed = [*ament_share_dirs(), Path(sys.prefix) / "share" / PACKAGE]
    root = source_root()
    if root is None:
        return _unique(installed)
    return _unique([root, *installed])


def candidates(relative: Path | str) -> list[Path]:
    """Every path `relative` (e.g. config/robot.yaml) is looked for at, in order."""
    rel = Path(relative)
    out = []
    root = source_root()
    for base in share_dirs():
        if root is not None and base == root and rel == FIRMWARE_SHARE:
            out.append(root / FIRMWARE_BUILD)  # a checkout has the build output, not a copy
        else:
            out.append(base / rel)
    return out


def find(relative: Path | str, how_to_override: str) -> Path:
    """The first existing file among candidates(relative), else ResourceError.

    `how_to_override`: how the user passes another file, e.g. "-p hardware_profile:=FILE";
    it ends the error line.
    """
    tried = candidates(relative)
    for path in tried:
        if path.is_file():
            return path
    raise ResourceError(f"{Path(relative).name} not found (tried {', '.join(map(str, tried))}); "
                        f"pass another with {how_to_override}")


def config_file(name: str, how_to_override: str) -> Path:
    """config/NAME (e.g. hardware_itv2050.yaml) by the package's one rule."""
    return find(Path("config") / name, how_to_override)


def firmware_elf() -> Path | None:
    """The firmware ELF if one is shipped or built, else None (the caller may build it)."""
    for path in candidates(FIRMWARE_SHARE):
        if path.is_file():
            return path
    return None


def check_readable(path: Path | str, what: str, how_to_override: str) -> Path:
    """`path` if it is a readable file, else ResourceError naming it and the way to another."""
    file = Path(path)
    if not file.is_file():
        reason = "is a directory" if file.is_dir() else "does not exist"
        raise ResourceError(f"{what} {file} {reason}; pass another with {how_to_override}")
    if not os.access(file, os.R_OK):
        raise ResourceError(f"{what} {file} is not readable; pass another with {how_to_override}")
    return file


def _unique(paths: list[Path]) -> list[Path]:
    seen: set[Path] = set()
    out = []
    for p in paths:
        key = p.resolve() if p.exists() else p
        if key not in seen:
            seen.add(key)
            out.append(p)
    return out
