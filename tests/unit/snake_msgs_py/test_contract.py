"""The checks every command passes (snake_msgs_py.contract), without ROS."""

import math
import re

import pytest

from snake_msgs_py.contract import CommandError, check_pressures, check_valves


def test_valid_commands_pass_as_tuples() -> None:
    assert check_valves([1, 0, 0, 1, 1, 0]) == (1, 0, 0, 1, 1, 0)
    assert check_pressures([0, 2.5e5, 6.5e5], 6.5e5) == (0.0, 2.5e5, 6.5e5)


@pytest.mark.parametrize(("values", "text"), [
    ([1, 0, 1], "valve_states has 3 values; exactly 6 are allowed, in the order tail_left"),
    ([1, 0, 1, 0, 2, 0], "valve head_left = 2; allowed: 0 (vented) or 1 (open)"),
])
def test_a_bad_valve_command_names_the_value_and_what_is_allowed(values, text) -> None:
    with pytest.raises(CommandError, match=f"^{re.escape(text)}"):
        check_valves(values)


@pytest.mark.parametrize(("values", "text"), [
    ([1e5, 1e5], "pressure_setpoints has 2 values; exactly 3 are allowed"),
    ([1e5, math.inf, 1e5], "setpoint middle_regulator = inf Pa; allowed: 0 to 650000 Pa"),
    ([1e5, 1e5, -1.0], "setpoint head_regulator = -1.0 Pa; allowed: 0 to 650000 Pa"),
    ([7e5, 1e5, 1e5], "setpoint tail_regulator = 700000.0 Pa; allowed: 0 to 650000 Pa"),
])
def test_a_bad_setpoint_names_the_regulator_and_the_range(values, text) -> None:
    with pytest.raises(CommandError, match=f"^{re.escape(text)}"):
        check_pressures(values, 6.5e5)
