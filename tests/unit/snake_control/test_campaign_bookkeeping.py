"""snake_control.campaign.bookkeeping: the output directory (fresh, or resumed only for the same
protocol), the trials left to run, trials.csv after every trial, the progress line and the
summary at the end. No ROS: the rows are made by hand."""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
import yaml

from snake_control.campaign.bookkeeping import Campaign, clock_text, prepare_out
from snake_control.campaign.config import config_from_mapping
from snake_control.campaign.results import INCOMPLETE, TrialKey, read_trials, write_trials
from snake_msgs_py.summary import SUMMARY_COLUMNS
from snake_sim.simulate import run_valves
from tests.support.campaign_rows import trial_row
from tests.support.figures import assert_drawn_figure

#: Two pressures x two trials, one direction: four trials of 6 s.
SMALL = config_from_mapping({"directions": ["forward"], "pressures_MPa": [0.4, 0.6],
                             "trials": 2, "duration_s": 6.0})


def test_a_fresh_directory_is_made_and_keeps_the_protocol(tmp_path: Path) -> None:
    out = tmp_path / "new" / "out"
    assert prepare_out(SMALL, out, resume=False) == []
    assert yaml.safe_load((out / "campaign.yaml").read_text()) == SMALL.as_dict()
    # --resume on a directory with no campaign in it starts one
    assert prepare_out(SMALL, tmp_path / "other", resume=True) == []


def test_a_directory_holding_a_campaign_needs_resume(tmp_path: Path) -> None:
    write_trials(tmp_path / "trials.csv", [trial_row("forward", 0.4, 1, 0.01)])
    why = prepare_out(SMALL, tmp_path, resume=False)
    assert isinstance(why, str) and f"--out {tmp_path}" in why and "--resume" in why
    assert not (tmp_path / "campaign.yaml").exists()  # refused: nothing written


def test_resume_returns_the_rows_so_far(tmp_path: Path) -> None:
    assert prepare_out(SMALL, tmp_path, resume=False) == []
    rows = [trial_row("forward", 0.4, 1, 0.01), trial_row("forward", 0.4, 2, None).incomplete(2)]
    write_trials(tmp_path / "trials.csv", rows)
    assert sorted(prepare_out(SMALL, tmp_path, resume=True), key=lambda r: r.key) == rows


def test_resume_allows_another_real_time_factor(tmp_path: Path) -> None:
    """How fast, not what: the results do not depend on it."""
    assert prepare_out(SMALL, tmp_path, resume=False) == []
    faster = replace(SMALL, real_time_factor=SMALL.real_time_factor * 4)
    assert prepare_out(faster, tmp_path, resume=True) == []
    assert yaml.safe_load((tmp_path / "campaign.yaml").read_text()) == faster.as_dict()


@pytest.mark.parametrize("key, value", [("trials", 3), ("duration_s", 12.0),
                                        ("pressures_MPa", (0.4, 0.5)), ("mode", "peristaltic")])
def test_resume_refuses_a_changed_protocol(tmp_path: Path, key: str, value: Any) -> None:
    assert prepare_out(SMALL, tmp_path, resume=False) == []
    saved = (tmp_path / "campaign.yaml").read_text()
    changed = replace(SMALL, **{key: value})
    why = prepare_out(changed, tmp_path, resume=True)
    assert isinstance(why, str), why
    assert f"{key} = {changed.as_dict()[key]!r} in the config" in why
    assert f"ran {key} = {SMALL.as_dict()[key]!r}" in why and "same protocol" in why
    assert (tmp_path / "campaign.yaml").read_text() == saved  # the old protocol is kept


@pytest.mark.parametrize("saved, why", [("trials: [3\n", "cannot read"),
                                        ("- 3\n", "allowed is the same protocol")])
def test_resume_refuses_an_unreadable_protocol(tmp_path: Path, saved: str, why: str) -> None:
    (tmp_path / "campaign.yaml").write_text(saved)
    answer = prepare_out(SMALL, tmp_path, resume=True)
    assert isinstance(answer, str) and answer.startswith("--resume: ") and why in answer, answer


def test_resume_refuses_a_broken_trials_file(tmp_path: Path) -> None:
    assert prepare_out(SMALL, tmp_path, resume=False) == []
    (tmp_path / "trials.csv").write_text("direction,pressure_MPa\nforward,high\n")
    answer = prepare_out(SMALL, tmp_path, resume=True)
    assert isinstance(answer, str) and answer.startswith("--resume: "), answer


def test_a_resumed_campaign_runs_only_what_is_not_complete(tmp_path: Path) -> None:
    """Complete trials are skipped; an incomplete one runs again, in the protocol's order; a
    row of another protocol's trial is dropped."""
    rows = [trial_row("forward", 0.6, 1, 0.02), trial_row("forward", 0.4, 2, None).incomplete(3),
            trial_row("forward", 0.5, 1, 0.01), trial_row("reverse", 0.4, 1, -0.01)]
    campaign = Campaign(SMALL, tmp_path, rows)
    assert campaign.todo() == [TrialKey("forward", 0.4, 1), TrialKey("forward", 0.4, 2),
                               TrialKey("forward", 0.6, 2)]
    assert set(campaign.rows) == {TrialKey("forward", 0.6, 1), TrialKey("forward", 0.4, 2)}
    assert campaign.index[TrialKey("forward", 0.6, 2)] == 4


def test_each_trial_is_on_disk_when_it_ends(tmp_path: Path, capsys) -> None:
    campaign = Campaign(SMALL, tmp_path, [])
    first = trial_row("forward", 0.4, 1, 0.0123)
    campaign.record(first, wall_s=10.0, stacks=1)
    assert read_trials(tmp_path / "trials.csv") == [first]
    line = capsys.readouterr().out
    # three trials left at 10 s each on one stack
    assert line.startswith("trial 1/4 (forward 0.4 MPa trial 1): 1.230 cm/s from odom; ")
    assert "remaining ~0:30 (3 trials left)" in line, line

    cut = trial_row("forward", 0.4, 2, 0.02).incomplete(2.5)
    campaign.record(cut, wall_s=99.0, stacks=1)
    assert "trial 2/4 (forward 0.4 MPa trial 2) stopped after 2.5 s: marked incomplete" in \
        capsys.readouterr().out
    assert [r.status for r in read_trials(tmp_path / "trials.csv")].count(INCOMPLETE) == 1
    assert campaign.walls == [10.0]  # a cut trial says nothing about how long one takes

    campaign.record(trial_row("forward", 0.6, 1, None), wall_s=30.0, stacks=2)
    # two left (the cut one and 0.6 #2), at the mean 20 s, on two stacks
    assert "no speed; " in (line := capsys.readouterr().out)
    assert "remaining ~0:20 (2 trials left)" in line, line
    assert len(read_trials(tmp_path / "trials.csv")) == 3


@pytest.mark.parametrize("seconds, text", [(0, "0:00"), (59.4, "0:59"), (61.6, "1:02"),
                                           (3600, "60:00"), (-5, "0:00")])
def test_clock_text_is_minutes_and_seconds(seconds: float, text: str) -> None:
    assert clock_text(seconds) == text


def test_the_summary_at_the_end_holds_the_complete_trials_and_the_model(tmp_path: Path) -> None:
    config = replace(SMALL, pressures_MPa=(0.55,))
    campaign = Campaign(config, tmp_path, [trial_row("forward", 0.55, 1, 0.010),
                                           trial_row("forward", 0.55, 2, 0.014)])
    campaign.record(trial_row("forward", 0.55, 2, None).incomplete(1.0), 1.0, 1)
    campaign.finish()
    with open(tmp_path / "summary.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == SUMMARY_COLUMNS and len(rows) == 1
    row = rows[0]
    assert (row["direction"], float(row["pressure_MPa"]), int(row["n"])) == ("forward", 0.55, 1)
    assert float(row["mean_speed_m_s"]) == pytest.approx(0.010)
    # the offline model's run of the condition (the protocol's gait is the robot's default)
    assert float(row["model_speed_m_s"]) == pytest.approx(run_valves(0.55, 6.0).speed_m_s)
    assert_drawn_figure(tmp_path / "campaign.png")

