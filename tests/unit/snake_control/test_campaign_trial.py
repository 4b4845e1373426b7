"""A simulated trial (snake_control.campaign.trial.sim_trial) against a scripted stack, without
ROS: the campaign's decisions, which the ROS tests reach only on a machine slow enough."""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path

import pytest

from snake_control.campaign.config import config_from_mapping
from snake_control.campaign.results import TrialKey
from snake_control.campaign.speed import Pose2D
from snake_control.campaign.trial import START_ATTEMPTS, NotStartedError, sim_trial

STEP_S = 0.02


class ScriptedStack:
    """The recorder's side of a simulated trial: resets, starts and stops a gait whose anchor
    is `anchor_offset_s` away from each reset (0: at it), on a clock that advances only while
    the trial waits. The robot moves only while the gait runs (1 cm per simulated second)."""

    def __init__(self, anchor_offset_s: float) -> None:
        self.topics = {"odom": "nav_msgs/msg/Odometry"}
        self.anchor_offset_s = anchor_offset_s
        self.t = 10.0
        self.x = 0.0
        self.running = False
        self.poses: list[Pose2D] | None = None
        self.calls: list[str] = []

    def _pose(self) -> None:
        if self.poses is not None:
            self.poses.append(Pose2D(self.t, self.x, 0.0, 0.0))

    def set_gait(self, values: dict[str, object], timeout: float) -> None:
        self.calls.append("set_gait")

    def reset_sim(self, timeout: float, stop: threading.Event | None = None) -> float:
        self.calls.append("reset")
        self.x = 0.0
        self._pose()
        return self.t

    def start_gait(self, timeout: float, stop: threading.Event | None = None) -> float:
        self.calls.append("start")
        self.running = True
        return self.t + self.anchor_offset_s

    def stop_gait(self, timeout: float, stop: threading.Event | None = None) -> None:
        self.calls.append("stop")
        self.running = False

    def wait_for(self, pred: Callable[[], bool], timeout: float, what: str,
                 stop: threading.Event | None = None) -> None:
        for _ in range(100_000):
            if pred():
                return
            self.t = round(self.t + STEP_S, 9)
            if self.running:
                self.x += 0.01 * STEP_S
            self._pose()
        raise TimeoutError(what)

    def now(self) -> float:
        return self.poses[-1].t if self.poses else self.t

    def start_trial(self, bag: object) -> None:
        self.bag = bag
        self.poses = []

    def end_trial(self) -> list[Pose2D]:
        self.bag.close()  # type: ignore[attr-defined]
        poses, self.poses = self.poses or [], None
        return poses


CONFIG = config_from_mapping({"pressures_MPa": [0.5], "directions": ["forward"], "trials": 1,
                              "duration_s": 12.0})
KEY = TrialKey("forward", 0.5, 1)


def test_a_gait_started_at_the_reset_is_measured(tmp_path: Path) -> None:
    stack = ScriptedStack(0.0)
    row = sim_trial(stack, CONFIG, KEY, tmp_path, threading.Event(),  # type: ignore[arg-type]
                    lambda: None)
    assert row.complete and row.source == "odom"
    assert row.speed_m_s == pytest.approx(0.01, rel=1e-6)
    assert stack.calls == ["set_gait", "reset", "start", "stop"]


@pytest.mark.parametrize("offset_s", [-STEP_S, STEP_S])
def test_a_gait_that_never_starts_at_the_reset_is_refused_not_measured(
        tmp_path: Path, offset_s: float) -> None:
    """Every start misses its reset (the gait's clock behind it, or the simulation's ahead):
    after the last attempt the gait is stopped, and a measurement would time a robot at rest
    (0.0 m/s once the anchor is after the reset). The trial is refused instead, naming why."""
    stack = ScriptedStack(offset_s)
    with pytest.raises(NotStartedError, match="did not start at the simulation's reset"):
        sim_trial(stack, CONFIG, KEY, tmp_path, threading.Event(),  # type: ignore[arg-type]
                  lambda: None)
    assert stack.calls.count("start") == START_ATTEMPTS
    assert stack.calls[-1] == "stop" and not stack.running
