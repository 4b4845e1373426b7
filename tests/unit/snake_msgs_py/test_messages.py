"""The contract's conversions, refusal kinds, and the copy of the topic table in docs/ros.md."""

import math
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy", reason="needs the ROS 2 message packages")

from std_msgs.msg import Float64MultiArray, UInt8MultiArray  # noqa: E402

from snake_msgs_py import messages  # noqa: E402
from snake_msgs_py.robot import VALVE_NAMES  # noqa: E402

DOC = Path(__file__).resolve().parents[3] / "docs" / "ros.md"


def test_valves_and_pressures_round_trip_with_labelled_layouts():
    msg = messages.valves_to_msg((1, 0, 0, 1, 1, 0))
    assert messages.valves_from_msg(msg) == (1, 0, 0, 1, 1, 0)
    assert msg.layout.dim[0].label.endswith(",".join(VALVE_NAMES))
    p = messages.pressures_to_msg((4e5, 5e5, 6e5))
    assert messages.pressures_from_msg(p, 6.5e5) == (4e5, 5e5, 6e5)


@pytest.mark.parametrize(("data", "kind"), [
    ([1, 0, 1], "valve_states wrong length"),
    ([1, 0, 1, 0, 3, 0], "valve_states out of range"),
])
def test_malformed_valve_messages_are_refused_by_kind(data, kind):
    msg = UInt8MultiArray()
    msg.data = data
    with pytest.raises(messages.MalformedCommand) as err:
        messages.valves_from_msg(msg)
    assert err.value.kind == kind


@pytest.mark.parametrize(("data", "kind", "text"), [
    ([5e5, 5e5], "pressure_setpoints wrong length", "has 2 values"),
    ([5e5, math.nan, 5e5], "pressure_setpoints not finite", "middle_regulator = nan"),
    ([5e5, 5e5, 7e5], "pressure_setpoints out of range", "0 to 650000 Pa"),
])
def test_malformed_pressure_messages_are_refused_by_kind(data, kind, text):
    msg = Float64MultiArray()
    msg.data = data
    with pytest.raises(messages.MalformedCommand, match=text) as err:
        messages.pressures_from_msg(msg, 6.5e5)
    assert err.value.kind == kind
    assert kind in messages.REFUSAL_KINDS


def test_readme_topic_table_is_the_contracts():
    assert messages.topic_table_markdown() in DOC.read_text(encoding="utf-8")


def test_next_event_carries_the_edge_time_and_the_command_just_sent():
    from snake_msgs_py.command import Command

    sent = Command((1, 0, 0, 1, 1, 0), (5.5e5, 5.5e5, 5.5e5))
    msg = messages.next_event_to_msg(messages.NextEvent(12.345678901, sent))
    assert [d.label for d in msg.layout.dim] == list(messages.NEXT_EVENT_LABELS)
    back = messages.next_event_from_msg(msg)
    assert back.next_edge_s == 12.345678901 and back.sent == sent
    # stopped: no next edge (0 on the wire), the safe state sent
    stopped = messages.next_event_from_msg(
        messages.next_event_to_msg(messages.NextEvent(math.inf, Command.safe())))
    assert math.isinf(stopped.next_edge_s) and stopped.sent.is_safe


@pytest.mark.parametrize(("data", "text"), [
    ([1.0, 1, 0, 0, 1, 1, 0, 5e5, 5e5], "has 9 entries: allowed is exactly 10"),
    ([1.0, 1, 0, 0, 1, 2, 0, 5e5, 5e5, 5e5], "valve"),
    ([1.0, 1, 0, 0, 1, 1, 0, 5e5, math.nan, 5e5], "setpoint"),
])
def test_a_malformed_next_event_is_refused(data, text):
    with pytest.raises(messages.CommandError, match=text):
        messages.next_event_from_msg(Float64MultiArray(data=data))
