"""snake_control.campaign.results: trials.csv written and read back, and the summary of the
complete trials."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from snake_control.campaign.config import CampaignConfig
from snake_control.campaign.results import INCOMPLETE, read_trials, summarize, write_trials
from tests.support.campaign_rows import trial_row


def test_trials_csv_round_trips_in_protocol_order(tmp_path: Path) -> None:
    rows = [trial_row("reverse", 0.4, 1, 0.007), trial_row("forward", 0.6, 2, 0.018),
            trial_row("forward", 0.6, 1, None).incomplete(3.5),
            trial_row("forward", 0.4, 1, 0.0095)]
    path = tmp_path / "trials.csv"
    write_trials(path, rows)
    lines = path.read_text().splitlines()
    assert lines[0] == ("direction,pressure_MPa,trial,duration_s,speed_m_s,distance_m,source,"
                        "bag,status")
    assert [ln.split(",")[:3] for ln in lines[1:]] == [
        ["forward", "0.4", "1"], ["forward", "0.6", "1"], ["forward", "0.6", "2"],
        ["reverse", "0.4", "1"]]
    assert lines[2] == "forward,0.6,1,3.5,,,,bags/forward_0.6_1,incomplete"
    back = read_trials(path)
    assert sorted(back, key=lambda r: r.key) == sorted(rows, key=lambda r: r.key)
    assert [r.status for r in back].count(INCOMPLETE) == 1


def test_summary_is_mean_and_sample_std_of_complete_trials() -> None:
    config = CampaignConfig(pressures_MPa=(0.4, 0.6), directions=("forward",), trials=3)
    rows = [trial_row("forward", 0.4, 1, 0.010), trial_row("forward", 0.4, 2, 0.012),
            trial_row("forward", 0.4, 3, 0.011).incomplete(2.0), trial_row("forward", 0.6, 1, 0.02)]
    out = summarize(config, rows, {("forward", 0.4): 0.0105, ("forward", 0.6): None})
    assert [(r.pressure_MPa, r.n) for r in out] == [(0.4, 2), (0.6, 1)]
    assert out[0].mean_speed_m_s == pytest.approx(0.011)
    assert out[0].std_speed_m_s == pytest.approx(np.std([0.010, 0.012], ddof=1))
    assert out[0].model_speed_m_s == 0.0105
    assert out[1].std_speed_m_s is None and out[1].cells()[4:] == ["", ""]
