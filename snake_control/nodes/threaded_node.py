"""A node that a program runs beside its own work: bringup's recorder, the campaign's recorder
and valve_check.

Each program waits, calls services and decides in its main thread while its node receives in
another. The node gets a context of its own, initialised without rclpy's signal handlers, so
the program keeps Ctrl-C for its own ordered stop and shuts down only what it started.

rclpy is imported when a node is made, not with this module: the campaign's pure parts import
their shell's module without ROS (tests/unit/test_pure_core.py).
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

#: How long one pass of the spin thread blocks, so that a shutdown is seen soon.
SPIN_TIMEOUT_S = 0.05
#: How often `wait_for` polls its condition.
POLL_S = 0.02
#: A request with no answer after this long is sent again (see `call`): not a deadline.
RESEND_S = 2.0


class SpinError(RuntimeError):
    """The node's spin thread ended on an exception: nothing is received any more."""


class ThreadedNode:
    """`self.node` in a context of its own, spun by a daemon thread from `start_spinning()`.

    A subclass makes its subscriptions and publishers after `__init__` and then calls
    `start_spinning()`; it may override `check()` (called while waiting: raise to stop waiting,
    e.g. a child process has exited) and `timeout_error()` (the exception a wait ends with).
    A callback that raises ends the spin thread; every wait then raises SpinError naming the
    exception, instead of waiting out its timeout for messages that can no longer arrive.
    """

    def __init__(self, program: str, name: str, ros_args: Sequence[str], *,
                 domain_id: int | None = None, use_sim_time: bool | None = None,
                 parameter_services: bool = True) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter
        from rclpy.signals import SignalHandlerOptions

        self.context = Context()
        rclpy.init(args=[program, *ros_args], context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        overrides = [] if use_sim_time is None else [Parameter("use_sim_time",
                                                               value=use_sim_time)]
        self.node = rclpy.create_node(name, context=self.context,
                                      start_parameter_services=parameter_services,
                                      parameter_overrides=overrides)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread: threading.Thread | None = None
        self._spin_error: BaseException | None = None
        self._clients: dict[str, Any] = {}

    def start_spinning(self) -> None:
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
        except Exception as exc:
            if self.context.ok():  # not the context shut down under a spin_once: a failure
                self._spin_error = exc

    # --- waiting and calling --------------------------------------------------------------------

    def check(self) -> None:
        """Called on every poll of `wait_for`; raise to end the wait."""

    def timeout_error(self, what: str, timeout: float) -> Exception:
        return TimeoutError(f"{what}: not within {timeout:g} s")

    def wait_for(self, pred: Callable[[], bool], timeout: float, what: str) -> None:
        """Poll `pred` until it holds; `timeout_error` after `timeout` wall seconds, SpinError
        at once if the spin thread has ended on an exception."""
        deadline = time.monotonic() + timeout
        while not pred():
            self.check()
            if self._spin_error is not None:
                raise SpinError(f"{what}: {self.node.get_name()} receives nothing any more: its "
                                f"spin thread ended on {type(self._spin_error).__name__}: "
                                f"{self._spin_error}") from self._spin_error
            if time.monotonic() > deadline:
                raise self.timeout_error(what, timeout)
            time.sleep(POLL_S)

    def call(self, service: str, srv_type: Any, request: Any, timeout: float) -> Any:
        """One service call, waited for by `wait_for` (so `check` runs while it is pending).

        The client is made once per service and kept: a new one is a new pair of endpoints to
        discover. A request still unanswered after RESEND_S is sent again, and the first answer
        to any of them is the call's: Fast DDS drops a server's answer when the server has not
        yet discovered the client's reply reader 100 ms after the request came (rclpy then only
        warns "failed to send response"), and the client would wait for it in vain. So only
        requests that may be repeated come here: parameters, the gait's enable (an enabled gait
        answers with its anchor again), the simulation's reset."""
        client = self._clients.get(service)
        if client is None:
            client = self._clients[service] = self.node.create_client(srv_type, service)
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"service {service} did not appear within {timeout:g} s")
        futures = [client.call_async(request)]
        sent_at = [time.monotonic()]

        def answered() -> bool:
            if any(f.done() for f in futures):
                return True
            if time.monotonic() - sent_at[-1] >= RESEND_S and client.service_is_ready():
                futures.append(client.call_async(request))
                sent_at.append(time.monotonic())
            return False

        try:
            self.wait_for(answered, timeout, f"no answer from {service}")
        except TimeoutError as exc:
            there = "still available" if client.service_is_ready() else "gone"
            raise TimeoutError(f"{exc} ({len(futures)} requests sent; the service is "
                               f"{there})") from None
        return next(f for f in futures if f.done()).result()

    def close(self) -> None:
        """Shut the context down, then the spin thread, the executor and the node."""
        import rclpy

        with contextlib.suppress(Exception):
            rclpy.shutdown(context=self.context)
        self._clients.clear()
        if self._thread is not None:
            self._thread.join(timeout=2)
        with contextlib.suppress(Exception):
            self.executor.shutdown(timeout_sec=1)
            self.node.destroy_node()
