"""One trial of the protocol, on the simulation or on the robot: recorded, measured, one row.

A simulated trial resets the simulation (its clock holds there in lockstep), starts the gait
exactly at the reset, runs `duration_s` of simulated time and measures from `odom`. A trial on
the robot waits for the operator's Enter and for the bridge's link to the firmware (the gait's
first commands must reach the valves), runs `duration_s` on the system clock and measures from
`tracker_topic`, else from the distance the operator types. A trial stopped by Ctrl-C is a row
marked incomplete; the gait's safe state goes out first.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable
from pathlib import Path

from snake_control.campaign.bag import TrialBag
from snake_control.campaign.config import CampaignConfig
from snake_control.campaign.operator import Operator
from snake_control.campaign.recorder import TrialRecorder
from snake_control.campaign.results import INCOMPLETE, TrialKey, TrialRow
from snake_control.campaign.speed import Pose2D, trial_speed
from snake_control.cli_util import say
from snake_control.stack.client import StopRequestedError

#: Wall seconds to wait for a service answer or a condition during a trial.
CALL_TIMEOUT_S = 20.0
#: How often a trial on the simulation tries to start the gait exactly at the reset.
START_ATTEMPTS = 10
#: Wall seconds to wait, after a trial on the robot, for the tracker's pose of its end.
TRACKER_WAIT_S = 2.0
#: Simulated seconds of odometry past a trial's end to wait for (its last sample included).
ODOM_PAST_END_S = 0.05


class NotStartedError(RuntimeError):
    """A simulated trial whose gait never started at the reset: it did not run, and nothing
    is measured (its gait is stopped, so the robot would rest there: a speed of 0.0)."""


def _recorded(rec: TrialRecorder, key: TrialKey, out: Path,
              run: Callable[[list[float]], None], safe_stop: Callable[[], None]
              ) -> tuple[list[Pose2D], float] | TrialRow:
    """Record `run` into the trial's bag (it appends the gait's anchor t0 to its argument once
    the gait has started): the poses and t0, or the incomplete row if the campaign stops."""
    bag_rel = f"bags/{key.bag_name}"
    rec.start_trial(TrialBag(out / bag_rel, rec.topics))
    started: list[float] = []
    try:
        run(started)
    except (KeyboardInterrupt, StopRequestedError):
        safe_stop()
        ran = max(0.0, rec.now() - started[0]) if started else 0.0
        rec.end_trial()
        return TrialRow(key, round(ran, 3), None, None, "", bag_rel, INCOMPLETE)
    except BaseException:
        safe_stop()
        rec.end_trial()
        raise
    return rec.end_trial(), started[0]


def sim_trial(rec: TrialRecorder, config: CampaignConfig, key: TrialKey, out: Path,
              stop: threading.Event, safe_stop: Callable[[], None]) -> TrialRow:
    """One trial on the simulation, measured from odom."""
    c = config
    rec.set_gait({"direction": key.direction, "pressure": float(key.pressure_MPa)},
                 CALL_TIMEOUT_S)
    reset_at = math.nan

    def run(started: list[float]) -> None:
        nonlocal reset_at
        # lockstep holds the clock at the reset until the gait starts; the gait's pattern must
        # start there too, which it does unless its clock (a /clock behind) is not there yet:
        # then stop, reset and start again
        for _ in range(START_ATTEMPTS):
            reset_at = rec.reset_sim(CALL_TIMEOUT_S, stop)
            t0 = rec.start_gait(CALL_TIMEOUT_S, stop)
            if abs(t0 - reset_at) <= 1e-6:
                break
            rec.stop_gait(CALL_TIMEOUT_S)
        else:  # the gait is stopped: measuring now would time a robot at rest
            raise NotStartedError(
                f"{key.describe()}: the gait did not start at the simulation's reset in "
                f"{START_ATTEMPTS} attempts (the last reset at t = {reset_at:.6f} s, the gait "
                f"started at t = {t0:.6f} s): the trial did not run; --resume runs it again")
        started.append(t0)
        end = t0 + c.duration_s
        # sim time runs at real_time_factor; a slow machine runs it slower
        rec.wait_for(lambda: rec.now() >= end + ODOM_PAST_END_S,
                     c.duration_s / min(c.real_time_factor, 1.0) * 10 + CALL_TIMEOUT_S,
                     f"odometry up to t = {end:.3f} s", stop)
        rec.stop_gait(CALL_TIMEOUT_S)

    recorded = _recorded(rec, key, out, run, safe_stop)
    if isinstance(recorded, TrialRow):
        return recorded
    poses, t0 = recorded
    poses = [p for p in poses if p.t >= reset_at - 1e-6]  # before the reset: not this trial's
    measured = trial_speed(poses, t0, c.duration_s, c.period)
    return TrialRow(key, c.duration_s, measured.speed_m_s, measured.distance_m,
                    "odom" if measured.speed_m_s is not None else "", f"bags/{key.bag_name}")


def robot_trial(rec: TrialRecorder, config: CampaignConfig, key: TrialKey, out: Path,
                stop: threading.Event, safe_stop: Callable[[], None], operator: Operator,
                index: int, total: int) -> TrialRow:
    """One trial on the robot, measured by the tracker or the operator."""
    c = config
    rec.set_gait({"direction": key.direction, "pressure": float(key.pressure_MPa)},
                 CALL_TIMEOUT_S)
    operator.ready(key, index, total)

    def run(started: list[float]) -> None:
        # the gait's first commands must reach the valves: only once the firmware said READY
        rec.wait_for_link_up(CALL_TIMEOUT_S, stop)
        t0 = rec.start_gait(CALL_TIMEOUT_S, stop)
        started.append(t0)
        end = t0 + c.duration_s
        rec.wait_for(lambda: time.time() >= end, c.duration_s + CALL_TIMEOUT_S,
                     "the trial's end", stop)
        if c.tracker_topic:  # a pose at or after the end, if the tracker has one
            with contextlib.suppress(TimeoutError):
                rec.wait_for(lambda: rec.latest_pose_t >= end, TRACKER_WAIT_S,
                             "a tracker pose after the trial's end", stop)
        rec.stop_gait(CALL_TIMEOUT_S)

    recorded = _recorded(rec, key, out, run, safe_stop)
    if isinstance(recorded, TrialRow):
        return recorded
    poses, t0 = recorded
    bag_rel = f"bags/{key.bag_name}"
    measured = trial_speed(poses, t0, c.duration_s, c.period)
    if c.tracker_topic and measured.speed_m_s is not None:
        return TrialRow(key, c.duration_s, measured.speed_m_s, measured.distance_m, "tracker",
                        bag_rel)
    # no tracker, or it lost the robot for this trial: the operator's distance, if any
    if c.tracker_topic:
        say(f"{key.describe()}: the tracker gave no speed ({measured.why}): asking for the "
            "distance instead")
    typed = operator.distance_m(key)
    if typed is not None:
        return TrialRow(key, c.duration_s, typed / c.duration_s, typed, "operator", bag_rel)
    return TrialRow(key, c.duration_s, None, None, "", bag_rel)
