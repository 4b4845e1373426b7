"""ThreadedNode, the node beside a program's own work (the campaign's, bringup's, valve_check's):
a call whose answer is lost is asked again, and a spin thread that died is named at once."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from typing import Any

import pytest

from tests.support import rosproc

pytestmark = pytest.mark.ros

#: Failure bounds (not measurements): a loaded machine discovers and answers slowly.
TIMEOUT_S = 60.0


@pytest.fixture
def server(ros_env: rosproc.RosEnv) -> Iterator[tuple[Any, threading.Event, list[int]]]:
    """A Trigger service `slow_first` in its own context: its first request is held (no
    answer, as a dropped answer) until the event is set; the later ones are answered at once.
    Yields (the service's node, the event, the request count)."""
    import rclpy
    from rclpy.callback_groups import ReentrantCallbackGroup
    from rclpy.context import Context
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from std_srvs.srv import Trigger

    context = Context()
    rclpy.init(args=[], context=context, domain_id=ros_env.domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("server", context=context, start_parameter_services=False)
    release = threading.Event()
    count = [0]

    def answer(request: Any, response: Any) -> Any:
        count[0] += 1
        if count[0] == 1:
            release.wait(TIMEOUT_S)
            response.message = "first"
        else:
            response.message = f"request {count[0]}"
        response.success = True
        return response

    node.create_service(Trigger, "slow_first", answer, callback_group=ReentrantCallbackGroup())
    executor = MultiThreadedExecutor(num_threads=2, context=context)
    executor.add_node(node)
    spin = threading.Thread(target=executor.spin, daemon=True)
    spin.start()
    try:
        yield node, release, count
    finally:
        release.set()
        rclpy.shutdown(context=context)
        spin.join(timeout=10)
        executor.shutdown(timeout_sec=1)
        node.destroy_node()


def test_a_call_whose_answer_never_comes_is_answered_through_the_request_sent_again(
        ros_env: rosproc.RosEnv, server: tuple[Any, threading.Event, list[int]]) -> None:
    from std_srvs.srv import Trigger

    from snake_control.nodes.threaded_node import ThreadedNode

    _, release, count = server
    client = ThreadedNode("test", "caller", [], domain_id=ros_env.domain_id,
                          parameter_services=False)
    client.start_spinning()
    try:
        answer = client.call("slow_first", Trigger, Trigger.Request(), TIMEOUT_S)
        # answered while the first request is still held: by a request sent again
        assert not release.is_set()
        assert answer.message.startswith("request "), answer.message
        assert count[0] >= 2
    finally:
        release.set()
        client.close()


def test_a_spin_thread_ended_by_a_callback_ends_every_wait_naming_it(
        ros_env: rosproc.RosEnv, probe: rosproc.Probe) -> None:
    from std_msgs.msg import String

    from snake_control.nodes.threaded_node import SpinError, ThreadedNode

    class Failing(ThreadedNode):
        def __init__(self) -> None:
            super().__init__("test", "failing", [], domain_id=ros_env.domain_id,
                             parameter_services=False)
            self.node.create_subscription(String, "poison", self._on_message, 10)
            self.start_spinning()

        def _on_message(self, msg: Any) -> None:
            raise ValueError(f"cannot take {msg.data!r}")

    failing = Failing()
    try:
        pub = probe.publisher("poison", String)
        probe.wait_for_matched(pub)
        pub.publish(String(data="this"))
        with pytest.raises(SpinError, match=r"ValueError: cannot take 'this'"):
            failing.wait_for(lambda: False, TIMEOUT_S, "something that never comes")
    finally:
        failing.close()
