"""`snake-campaign --hardware` measured by the camera: the tracker node fed a synthetic video,
the bridge on snake-virtual-uno (the firmware in simavr), the operator's Enter from the test.

The video is a clip the tracker loops: the robot moves straight at a known speed for 16 s, then
stands with its head marker hidden (the tracker has lost it) for 8 s. The test presses Enter
for trial 1 early in a moving part (its truth: that speed) and for trial 2 early in a hidden
part (no speed from the tracker: the campaign asks for the distance, the fallback).
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy", reason="the campaign and the tracker are rclpy nodes")
pytest.importorskip("cv2", reason="the tracker needs OpenCV ('.[vision]')")

from tests.support import rosproc
from tests.support import synthetic_video as sv

PROTOCOL = {"pressures_MPa": [0.5], "directions": ["forward"], "trials": 2, "duration_s": 5.0,
            "period": 1.0, "tracker_topic": "tracker/pose"}
READY_PROMPT = "press Enter to start"
DISTANCE_PROMPT = "distance travelled in cm"


class Output:
    """A child's stdout read as it comes (the prompts end without a newline)."""

    def __init__(self, proc: subprocess.Popen[bytes]) -> None:
        assert proc.stdout is not None
        self._fd = proc.stdout.fileno()
        self.text = ""
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while chunk := os.read(self._fd, 4096):
            self.text += chunk.decode(errors="replace")

    def count(self, what: str) -> int:
        return self.text.count(what)


def _ended(proc: subprocess.Popen[bytes], stdout: Output) -> str:
    """What a campaign that ended early printed: its stdout and its stderr (where it says why)."""
    stderr = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    return f"{stdout.text}\n--- campaign stderr ---\n{stderr}"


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
def test_hardware_campaign_measures_each_trial_from_the_camera(tmp_path: Path, procs, probe,
                                                               ros_env) -> None:
    from geometry_msgs.msg import PoseStamped

    from tests.support import firmware_harness as fh

    fh.skip_without_toolchain("the --hardware campaign with the tracker")
    # 16 s of motion, then 20 s with the head hidden: a trial entered early in either part ends
    # in it even when the robot trial waits seconds for the bridge's link report to start
    clip = sv.loop_clip(tmp_path / "video", clip_s=36.0)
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
    stdout = Output(campaign)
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

        def enter_at(prompts: int, low: float, high: float) -> None:
            rosproc.wait_for(lambda: stdout.count(READY_PROMPT) >= prompts
                             or campaign.poll() is not None, 300.0, f"ready prompt {prompts}")
            assert campaign.poll() is None, _ended(campaign, stdout) + procs.outputs()
            rosproc.wait_for(lambda: at_phase(low, high), 2 * clip.clip_s,
                             f"the clip between {low} and {high} s")
            campaign.stdin.write(b"\n")  # type: ignore[union-attr]
            campaign.stdin.flush()  # type: ignore[union-attr]

        enter_at(1, 0.5, 2.0)  # trial 1: 5 s within the 16 s of motion
        enter_at(2, clip.moving_s + 0.5, clip.moving_s + 2.0)  # trial 2: the robot lost
        rosproc.wait_for(lambda: stdout.count(DISTANCE_PROMPT) >= 1
                         or campaign.poll() is not None, 120.0, "the distance prompt")
        assert campaign.poll() is None, _ended(campaign, stdout)  # the lost trial asks for a distance
        campaign.stdin.write(b"7.5\n")
        campaign.stdin.close()
        code = campaign.wait(timeout=300)
    finally:
        if campaign.poll() is None:
            campaign.kill()
            campaign.wait(timeout=30)
    stderr = campaign.stderr.read().decode() if campaign.stderr else ""
    assert code == 0, stdout.text + stderr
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
