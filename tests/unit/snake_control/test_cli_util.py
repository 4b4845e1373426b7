"""snake_control.cli_util: the programs' shared command-line pieces, and the error that names
the program that failed."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from snake_control import cli_util, resources
from snake_control.bringup import main as bringup_main
from snake_control.campaign import main as campaign_main

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture
def no_params_file(monkeypatch, tmp_path: Path) -> Path:
    """config/bringup.yaml found nowhere: not in a checkout, the ament index or sys.prefix."""
    monkeypatch.setattr(resources, "_ABOVE", tmp_path / "site-packages")
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    monkeypatch.setattr(sys, "prefix", str(tmp_path / "venv"))
    return tmp_path / "venv/share/snake_control/config" / cli_util.PARAMS_NAME


@pytest.mark.parametrize("program, run", [
    ("snake-bringup", lambda out: bringup_main.main(["snake-bringup", "--duration", "1"])),
    ("snake-campaign", lambda out: campaign_main.main(
        ["snake-campaign", "--config", str(ROOT / "config/campaign_paper.yaml"),
         "--out", str(out)])),
])
def test_a_missing_parameter_file_is_one_line_naming_the_program(
        no_params_file, tmp_path, capsys, program, run) -> None:
    with pytest.raises(SystemExit) as stop:
        run(tmp_path / "out")
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"{program}: bringup.yaml not found ("), err
    assert str(no_params_file) in err and err.endswith("pass another with --params-file FILE\n")
    assert not (tmp_path / "out").exists()  # refused before anything was written


def test_the_parameter_file_is_found_in_a_checkout() -> None:
    assert cli_util.default_params_file("snake-x") == ROOT / "config" / cli_util.PARAMS_NAME


@pytest.mark.parametrize("argv, own, forwarded", [
    (["--duration", "3"], ["--duration", "3"], []),
    (["--hardware", "--ros-args", "-p", "a:=1"], ["--hardware"], ["--ros-args", "-p", "a:=1"]),
    (["--ros-args"], [], ["--ros-args"]),
])
def test_split_ros_args_cuts_at_the_flag(argv, own, forwarded) -> None:
    assert cli_util.split_ros_args(argv) == (own, forwarded)
