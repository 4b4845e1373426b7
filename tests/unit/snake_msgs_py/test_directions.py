"""The one vocabulary of directions (snake_msgs_py.directions) and the names users type."""

import pytest

from snake_msgs_py import directions as d


def test_the_user_visible_names() -> None:
    assert d.GAIT_DIRECTIONS == ("forward", "reverse")  # gait `direction`, campaign `directions`
    assert set(d.SIM_DIRECTIONS) == {"forward", "reverse-friction", "reverse-signals"}


def test_each_gait_direction_has_the_simulator_direction_that_runs_its_signals() -> None:
    assert d.SIM_DIRECTION_OF_GAIT == {"forward": "forward", "reverse": "reverse-signals"}
    for gait, sim in d.SIM_DIRECTION_OF_GAIT.items():
        assert d.gait_direction_of(sim) == gait
    # the paper's simulated reverse swaps the friction, not the signals
    assert d.gait_direction_of("reverse-friction") == "forward"


def test_an_unknown_direction_is_refused_naming_key_value_and_choices() -> None:
    with pytest.raises(ValueError, match=r"^direction = 'backward'; allowed: forward, reverse$"):
        d.check_direction("backward", d.GAIT_DIRECTIONS)
    with pytest.raises(ValueError, match=r"^directions = 'reverse'; allowed: forward, "):
        d.check_direction("reverse", d.SIM_DIRECTIONS, key="directions")
    with pytest.raises(ValueError, match="reverse-signals"):
        d.gait_direction_of("reverse")  # a gait name is not a simulator name
    assert d.check_direction("reverse", d.GAIT_DIRECTIONS) == "reverse"
