"""`snake-campaign --hardware` measured by the camera: the tracker node fed a synthetic video,
the bridge on snake-virtual-uno (the firmware in simavr), the operator's Enter from the test.

The video is a clip the tracker loops (tests/support/synthetic_video.loop_clip): the robot moves
along the bed at a known speed for 28 s, its centre surging and swaying at the gait's period as
a gait's does, with the synthetic video's blur, noise, a lighting change and a frame with the
head hidden; then it stands with its head marker hidden (the tracker has lost it) for 20 s. The
test presses Enter for trial 1 early in a moving part (its truth: that speed, exact: over whole
periods the surge and the sway leave the displacement along the axis speed x time) and for
trial 2 early in a hidden part (no speed from the tracker: the campaign asks for the distance,
the fallback).
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy", reason="the campaign and the tracker are rclpy nodes")
pytest.importorskip("cv2", reason="the tracker needs OpenCV ('.[vision]')")

from tests.support import rosproc
from tests.support import synthetic_video as sv

# Why 14 s trials at T = 2 s and not 5 s at 1 s: the metric is the centre's displacement over
# the whole periods after two of warm-up, here 10 s, 0.30 m at the clip's 3 cm/s. The tracked
# centre is off by 0.6 mm RMS (1.4 mm at most) on this clip, so the two ends' errors make
# 0.85 mm RMS, 0.28 % of 0.30 m; over 5 s at 1 s (3 s, 0.12 m at 4 cm/s) the same errors would
# be 0.7 % RMS, so that 1 % was only 1.5 of those. A frame the tracker drops at a window's end
# leaves its neighbours 0.2 s apart: the straight line between them misses the 4 mm surge by at
# most 4 mm x (1 - cos(2 pi 0.1 s / 2 s)) = 0.2 mm, 0.07 %. Measured offline on this clip at 102
# start phases: at most 0.48 %, 0.47 % with a frame dropped at either end of the window. And a
# gap of up to a quarter period (0.5 s) is allowed (campaign/speed.py): a loaded machine's
# dropped frames do not cost the trial its speed.
PROTOCOL = {"pressures_MPa": [0.5], "directions": ["forward"], "trials": 2, "duration_s": 14.0,
            "period": 2.0, "tracker_topic": "tracker/pose"}
READY_PROMPT = "press Enter to start"
DISTANCE_PROMPT = "distance travelled in cm"


class Output:
    """One of a child's streams read as it comes (the prompts end without a newline; a stream
    left unread would stop the campaign once the pipe is full)."""

    def __init__(self, stream: IO[bytes] | None) -> None:
        assert stream is not None
        self._fd = stream.fileno()
        self.text = ""
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while chunk := os.read(self._fd, 4096):
            self.text += chunk.decode(errors="replace")

    def count(self, what: str) -> int:
        return self.text.count(what)


def _printed(proc: subprocess.Popen[bytes], stdout: Output, stderr: Output) -> str:
    """What the campaign printed so far, with its exit code: its stderr says why it ended (its
    own line `snake-campaign: ...` and its children's, passed through)."""
    return (f"campaign exit code {proc.poll()}\n--- campaign stdout ---\n{stdout.text}\n"
            f"--- campaign stderr ---\n{stderr.text}")


def _start_virtual_uno(procs: rosproc.ProcessGroup) -> tuple[rosproc.NodeProcess, str]:
    uno = procs.argv([sys.executable, "-m", "snake_control.hardware.virtual_uno"],
                     label="virtual-uno")
    lines: list[str] = []

    def first_line() -> bool:
        if not uno.alive():
            raise AssertionError(f"snake-virtual-uno exited early:\n{uno.output()}")
        lines[:] = uno.stdout().splitlines()
        return bool(lines)

    rosproc.wait_for(first_line, 120.0, "snake-virtual-uno's pty path")
    return uno, lines[0].strip()


@pytest.mark.firmware
@pytest.mark.ros
@pytest.mark.slow
def test_hardware_campaign_measures_each_trial_from_the_camera(tmp_path: Path, procs, probe,
                                                               ros_env) -> None:
    from geometry_msgs.msg import PoseStamped

    from tests.support import firmware_harness as fh

    fh.skip_without_toolchain("the --hardware campaign with the tracker")
    # 28 s of motion, then 20 s with the head hidden: a 14 s trial entered early in the motion
    # ends in it even when the robot trial waits up to 12 s for the bridge's link report to
    # start; one entered early in the hidden part gets no speed however it ends (a pose gap of
    # 20 s, or none at all)
    clip = sv.loop_clip(tmp_path / "video")
    assert clip.period_s == PROTOCOL["period"]
    _, pty = _start_virtual_uno(procs)
    poses = probe.record("tracker/pose", PoseStamped)
    procs.executable("tracker", "-p", f"setup:={clip.setup}", "-p", f"device:={clip.video}",
                     "-p", "loop:=true")
    config = tmp_path / "protocol.yaml"
    config.write_text(yaml.safe_dump(PROTOCOL), encoding="utf-8")
    out = tmp_path / "campaign"
    profile = rosproc.SOURCE_ROOT / "config" / "hardware_itv2050.yaml"
    campaign = subprocess.Popen(
        [*rosproc.executable_argv("campaign"), "--config", str(config), "--out", str(out),
         "--hardware", "--ros-args", "-p", f"port:={pty}", "-p", "boot_wait_s:=0.0",
         "-p", f"hardware_profile:={profile}"],
        cwd=rosproc.SOURCE_ROOT, env=ros_env.environ(), stdin=subprocess.PIPE,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert campaign.stdin is not None
    stdout, stderr = Output(campaign.stdout), Output(campaign.stderr)
    try:
        def clip_phase() -> float:
            """Seconds into the clip's current play, from the moving poses seen so far."""
            got = [m for m in poses.messages()]
            stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in got])
            x = np.array([m.pose.position.x for m in got])
            start = clip.clip_start(stamps[-20:], x[-20:])
            return (time.time() - start) % clip.clip_s

        def at_phase(low: float, high: float) -> bool:
            return len(poses) >= 5 and low <= clip_phase() <= high

        def printed() -> str:
            return _printed(campaign, stdout, stderr) + str(procs.outputs())

        def wait(pred: Callable[[], bool], timeout: float, what: str) -> None:
            """rosproc.wait_for, failing with what every process printed."""
            try:
                rosproc.wait_for(pred, timeout, what)
            except TimeoutError as exc:
                raise AssertionError(f"{exc}\n{printed()}") from None

        def enter_at(prompts: int, low: float, high: float) -> None:
            wait(lambda: stdout.count(READY_PROMPT) >= prompts or campaign.poll() is not None,
                 300.0, f"ready prompt {prompts}")
            assert campaign.poll() is None, printed()
            wait(lambda: at_phase(low, high), 2 * clip.clip_s,
                 f"the clip between {low} and {high} s")
            campaign.stdin.write(b"\n")  # type: ignore[union-attr]
            campaign.stdin.flush()  # type: ignore[union-attr]

        enter_at(1, 0.5, 2.0)  # trial 1: 14 s within the 28 s of motion
        enter_at(2, clip.moving_s + 0.5, clip.moving_s + 2.0)  # trial 2: the robot lost
        wait(lambda: stdout.count(DISTANCE_PROMPT) >= 1 or campaign.poll() is not None, 120.0,
             "the distance prompt")
        assert campaign.poll() is None, printed()  # the lost trial asks for a distance
        campaign.stdin.write(b"7.5\n")
        campaign.stdin.close()
        wait(lambda: campaign.poll() is not None, 300.0, "the campaign's end")
        code = campaign.wait()
    finally:
        if campaign.poll() is None:
            campaign.kill()
            campaign.wait(timeout=30)
    assert code == 0, _printed(campaign, stdout, stderr) + procs.outputs()
    assert stdout.count(DISTANCE_PROMPT) == 1, stdout.text  # only for the lost trial
    assert "the tracker gave no speed" in stdout.text, stdout.text
    with open(out / "trials.csv", newline="", encoding="utf-8") as f:
        trials = list(csv.DictReader(f))
    assert [(r["source"], r["status"]) for r in trials] == [("tracker", "complete"),
                                                           ("operator", "complete")], trials
    assert float(trials[0]["speed_m_s"]) == pytest.approx(clip.speed_m_s, rel=0.01), trials[0]
    assert float(trials[1]["distance_m"]) == pytest.approx(0.075)
    bag = out / trials[0]["bag"]
    assert any(p.suffix == ".mcap" for p in bag.iterdir())
    meta = yaml.safe_load((bag / "metadata.yaml").read_text(encoding="utf-8"))
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in meta["rosbag2_bagfile_information"]["topics_with_message_count"]}
    assert counts.get("tracker/pose", 0) >= 20, counts  # the poses are in the trial's bag
