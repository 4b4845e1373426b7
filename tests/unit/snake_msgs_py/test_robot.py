"""The robot's structure and order (snake_msgs_py.robot), as docs/ros.md states them."""

from snake_msgs_py import robot


def test_the_robot_has_three_segments_of_three_links_and_a_valve_each_side() -> None:
    assert (robot.N_SEGMENTS, robot.N_LINKS, robot.N_JOINTS) == (3, 9, 8)
    assert (robot.N_VALVES, robot.N_REGULATORS) == (6, 3)


def test_names_follow_the_one_order_tail_first_left_before_right() -> None:
    assert robot.VALVE_NAMES == ("tail_left", "tail_right", "middle_left", "middle_right",
                                 "head_left", "head_right")
    assert robot.REGULATOR_NAMES == ("tail_regulator", "middle_regulator", "head_regulator")
    assert robot.JOINT_NAMES[0] == "joint_1" and robot.JOINT_NAMES[-1] == "joint_8"
    assert robot.LINK_NAMES[0] == "link_1" and robot.LINK_NAMES[-1] == "link_9"
    assert len(set(robot.JOINT_NAMES)) == robot.N_JOINTS
    assert len(set(robot.LINK_NAMES)) == robot.N_LINKS
    assert (robot.VALVE_VENTED, robot.VALVE_OPEN) == (0, 1)
