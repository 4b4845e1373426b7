"""summary.csv's schema is one: what the campaign writes is what the fit reads."""

from __future__ import annotations

import csv

from snake_control.campaign.config import CampaignConfig
from snake_control.campaign.results import SummaryRow, write_summary
from snake_msgs_py.directions import SIM_DIRECTIONS as SIMULATOR_DIRECTIONS
from snake_msgs_py.summary import DIRECTIONS, SIMULATOR_DIRECTION, SUMMARY_COLUMNS, TRAVEL_SIGN
from snake_sim.fit_data import Condition, read_measurements


def test_a_campaign_summary_reads_back_as_the_fits_conditions(tmp_path):
    rows = [SummaryRow("forward", 0.4, 3, 0.0101, 0.0004, 0.0098),
            SummaryRow("reverse", 0.4, 1, -0.0083, None, -0.0079)]
    write_summary(tmp_path / "summary.csv", rows)
    with open(tmp_path / "summary.csv", newline="") as f:
        assert tuple(next(csv.reader(f))) == SUMMARY_COLUMNS
    forward, reverse = read_measurements(tmp_path / "summary.csv")
    assert forward == Condition("forward", 0.4, 3, 0.0101, 0.0004, 60.0)
    assert (reverse.direction, reverse.mean_speed_m_s, reverse.sim_direction) == (
        "reverse", -0.0083, "reverse-signals")


def test_every_campaign_direction_has_a_simulator_direction_and_a_travel_sign():
    assert CampaignConfig().directions == DIRECTIONS
    assert set(SIMULATOR_DIRECTION) == set(TRAVEL_SIGN) == set(DIRECTIONS)
    assert set(SIMULATOR_DIRECTION.values()) <= set(SIMULATOR_DIRECTIONS)
    assert TRAVEL_SIGN == {"forward": 1, "reverse": -1}  # head first +, tail first -
