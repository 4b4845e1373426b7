"""The repository names no path outside itself: a user who clones it has every file it cites.

Every tracked file (code, docs, config, scripts) is searched for the places this project's
material once lived outside it: a sibling `shared` or `seeds` folder reached with `../`, and
absolute paths under the machine's work directory. The patterns are assembled here so that
this file does not match itself.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

from tests.support import rosproc

ROOT = rosproc.SOURCE_ROOT
OUTSIDE = re.compile("|".join([
    re.escape("..") + r"/+(shared|seeds)\b",       # a sibling folder of the checkout
    r"(?<![\w.~-])/" + "work" + r"(/|\b)",           # the machine's work directory
]))
#: Folders that are not the project's (built, installed or cached) when git cannot list files.
NOT_SOURCE = {".git", ".venv", "build", "install", "log", "__pycache__", ".mypy_cache",
              ".ruff_cache", ".pytest_cache", ".hypothesis"}


def tracked_files() -> list[Path]:
    git = shutil.which("git")
    if git and (ROOT / ".git").exists():
        out = subprocess.run([git, "ls-files", "-z"], cwd=ROOT, capture_output=True,
                             check=True, timeout=60).stdout
        return [ROOT / name for name in out.decode().split("\0") if name]
    return [p for p in ROOT.rglob("*")
            if p.is_file() and not NOT_SOURCE & set(p.relative_to(ROOT).parts)]


def outside_references(text: str) -> list[str]:
    return [m.group(0) for m in OUTSIDE.finditer(text)]


def test_the_patterns_catch_what_they_are_for() -> None:
    up = "../"
    assert outside_references(f"see {up}shared/docs/model.md") == [up + "shared"]
    assert outside_references(f"({up}{up}seeds/paper.txt)") == [up + "seeds"]
    assert outside_references("cd /" + "work/main && make")
    assert not outside_references("docs/model.md, ../README.md, https://example.org/network")
    assert not outside_references("homework/ and artwork/ and ~/work-notes")


def test_no_tracked_file_names_a_path_outside_the_repository() -> None:
    files = tracked_files()
    assert any(p.name == "README.md" for p in files)
    found = {}
    for path in files:
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, FileNotFoundError):
            continue  # binary, or deleted in the working tree
        lines = [f"{n}: {line.strip()}" for n, line in enumerate(text.splitlines(), 1)
                 if outside_references(line)]
        if lines:
            found[str(path.relative_to(ROOT))] = lines
    assert not found, f"paths outside the repository: {found}"
