"""campaign.png shows each direction's speed along its own travel, as the paper's Fig. 12."""

from __future__ import annotations

import pytest

from snake_control.campaign.plot import series, write_plot
from snake_control.campaign.results import SummaryRow
from tests.support.figures import assert_drawn_figure


def test_reverse_is_drawn_tail_first_positive_and_forward_head_first_positive(tmp_path):
    rows = [SummaryRow("reverse", 0.55, 1, -0.009, None, None),
            SummaryRow("forward", 0.40, 3, 0.010, 0.001, 0.009),
            SummaryRow("reverse", 0.40, 3, -0.008, 0.002, -0.007),
            SummaryRow("forward", 0.55, 0, None, None, 0.012)]
    drawn = {s.direction: s for s in series(rows)}
    forward, reverse = drawn["forward"], drawn["reverse"]
    assert forward.pressures == [0.40] and forward.speeds_cm_s == pytest.approx([1.0])
    assert forward.model_cm_s == pytest.approx([0.9, 1.2])
    assert reverse.pressures == [0.40, 0.55]
    assert reverse.speeds_cm_s == pytest.approx([0.8, 0.9])
    assert reverse.stds_cm_s == pytest.approx([0.2, 0.0])
    assert reverse.model_pressures == [0.40] and reverse.model_cm_s == pytest.approx([0.7])
    assert reverse.label == "reverse (tail first)" and reverse.trials == 3
    # a reverse trial that went head first shows below zero
    [wrong_way] = series([SummaryRow("reverse", 0.4, 3, 0.002, 0.001, None)])
    assert wrong_way.speeds_cm_s == pytest.approx([-0.2])
    write_plot(tmp_path / "campaign.png", rows, "test")
    assert_drawn_figure(tmp_path / "campaign.png")
