"""The operator's prompts on the robot (snake_control.campaign.operator), on text streams."""

from __future__ import annotations

import io

import pytest

from snake_control.campaign.operator import Operator, OperatorGoneError
from snake_control.campaign.results import TrialKey


def key(direction: str) -> TrialKey:
    return TrialKey(direction=direction, pressure_MPa=0.45, trial=1)


def test_a_reverse_trial_says_tail_first_and_that_tail_first_is_negative() -> None:
    out = io.StringIO()
    op = Operator(io.StringIO("\n-12.5\n"), out)
    op.ready(key("reverse"), 19, 36)
    assert op.distance_m(key("reverse")) == pytest.approx(-0.125)
    ready, distance = out.getvalue().split("Enter to start ")
    assert "travels tail first" in ready and "tail first is negative" in ready, ready
    assert "positive head first" in ready, ready
    assert "tail first, as in reverse, is negative" in distance, distance


def test_a_forward_trial_has_no_reverse_hint() -> None:
    out = io.StringIO()
    op = Operator(io.StringIO("\n12.5\n"), out)
    op.ready(key("forward"), 1, 36)
    assert op.distance_m(key("forward")) == pytest.approx(0.125)
    assert "tail first" not in out.getvalue(), out.getvalue()
    assert "trial 1/36, forward 0.45 MPa trial 1: level the sand" in out.getvalue()


def test_a_bad_distance_is_refused_with_the_range_and_asked_again() -> None:
    out = io.StringIO()
    assert Operator(io.StringIO("abc\n20000\n\n"), out).distance_m(key("forward")) is None
    refusals = [line for line in out.getvalue().splitlines() if "refused" in line]
    assert len(refusals) == 2 and all("-10000 to 10000" in r for r in refusals), refusals


def test_the_end_of_the_input_is_no_operator() -> None:
    with pytest.raises(OperatorGoneError):
        Operator(io.StringIO(""), io.StringIO()).ready(key("forward"), 1, 1)
