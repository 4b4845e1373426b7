"""snake_control.resources: the one rule for finding the package's installed files."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from snake_control import resources
from snake_control.hardware import profile

ROOT = Path(__file__).resolve().parents[3]


def make_prefix(tmp: Path, files: dict[str, str]) -> Path:
    """An install prefix with the ament marker and share/snake_control/<files>."""
    marker = tmp / "share/ament_index/resource_index/packages/snake_control"
    marker.parent.mkdir(parents=True)
    marker.write_text("")
    for rel, text in files.items():
        f = tmp / "share/snake_control" / rel
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(text)
    return tmp


def test_a_checkout_reads_its_own_config_first(monkeypatch, tmp_path) -> None:
    prefix = make_prefix(tmp_path / "p", {"config/robot.yaml": "robot: {}\n"})
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    assert resources.source_root() == ROOT
    assert resources.config_file("robot.yaml", "-p x:=FILE") == ROOT / "config/robot.yaml"
    # then the ament index, then this interpreter's prefix
    dirs = resources.share_dirs()
    assert dirs[:2] == [ROOT, prefix / "share/snake_control"]
    assert Path(sys.prefix) / "share/snake_control" in dirs


def test_an_installed_copy_uses_the_ament_index_then_the_prefix(monkeypatch, tmp_path) -> None:
    """As installed (no setup.py above the module): ament index first, then sys.prefix."""
    monkeypatch.setattr(resources, "_ABOVE", tmp_path / "site-packages")
    first = make_prefix(tmp_path / "a", {"config/only_a.yaml": "a"})
    empty = tmp_path / "no_marker"
    empty.mkdir()
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{empty}:{first}")
    assert resources.source_root() is None
    assert resources.share_dirs()[0] == first / "share/snake_control"
    assert resources.config_file("only_a.yaml", "x") == \
        first / "share/snake_control/config/only_a.yaml"

    monkeypatch.delenv("AMENT_PREFIX_PATH")
    fake_prefix = make_prefix(tmp_path / "venv", {"config/robot.yaml": "r",
                                                 "firmware/snake_firmware.elf": "elf"})
    monkeypatch.setattr(sys, "prefix", str(fake_prefix))
    assert resources.share_dirs() == [fake_prefix / "share/snake_control"]
    assert resources.config_file("robot.yaml", "x") == \
        fake_prefix / "share/snake_control/config/robot.yaml"
    assert resources.firmware_elf() == \
        fake_prefix / "share/snake_control/firmware/snake_firmware.elf"


def test_a_missing_file_is_one_line_naming_every_path_and_the_way_out(monkeypatch,
                                                                        tmp_path) -> None:
    monkeypatch.setattr(resources, "_ABOVE", tmp_path / "site-packages")
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    monkeypatch.setattr(sys, "prefix", str(tmp_path / "venv"))
    with pytest.raises(resources.ResourceError) as err:
        resources.config_file("bringup.yaml", "--params-file FILE")
    text = str(err.value)
    assert "\n" not in text
    assert str(tmp_path / "venv/share/snake_control/config/bringup.yaml") in text
    assert text.endswith("pass another with --params-file FILE")
    assert resources.firmware_elf() is None


def test_the_default_hardware_profile_missing_is_a_profile_error(monkeypatch, tmp_path) -> None:
    monkeypatch.setattr(resources, "_ABOVE", tmp_path / "site-packages")
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    monkeypatch.setattr(sys, "prefix", str(tmp_path / "venv"))
    with pytest.raises(profile.ProfileError, match=r"hardware_itv2050.yaml not found .*"
                       r"pass another with -p hardware_profile:=FILE$"):
        profile.load()


@pytest.mark.parametrize("content, why", [(None, "cannot read"), ("a: [1,\n", "not valid YAML")])
def test_a_bad_profile_file_is_one_line_with_the_way_out(tmp_path, content, why) -> None:
    f = tmp_path / "p.yaml"
    if content is not None:
        f.write_text(content)
    with pytest.raises(profile.ProfileError) as err:
        profile.load(f)
    text = str(err.value)
    assert "\n" not in text and str(f) in text and why in text
    assert text.endswith("pass another with -p hardware_profile:=FILE")
