"""The tracker node, a real process over real DDS, fed a synthetic video file of the robot
moving straight along the bed at a known speed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="the tracker node is an rclpy node")
pytest.importorskip("cv2", reason="the tracker needs OpenCV ('.[vision]')")

from snake_control.campaign.speed import yaw_from_quaternion
from tests.support import rosproc
from tests.support import synthetic_video as sv

SPEED_M_S = 0.03
FPS = 15.0
DURATION_S = 8.0


def _video(directory: Path) -> tuple[Path, Path]:
    scene = sv.BedScene(sv.oblique_camera())
    run = sv.straight_run(SPEED_M_S, DURATION_S, FPS, x0=0.3, y0=0.3)
    sv.write_video(directory / "straight.avi", scene, run, FPS, sv.Effects())
    sv.write_setup(directory / "tracking.yaml")
    return directory / "straight.avi", directory / "tracking.yaml"


def _values(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


@pytest.mark.ros
def test_the_node_publishes_the_robots_pose_on_the_bed_and_its_diagnostics(
        tmp_path: Path, procs, probe) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped

    video, setup = _video(tmp_path)
    poses = probe.record("tracker/pose", PoseStamped)
    diags = probe.record("/diagnostics", DiagnosticArray)
    node = procs.executable("tracker", "-p", f"setup:={setup}", "-p", f"device:={video}",
                            "-p", "diagnostics_period_s:=0.2")

    def ended() -> bool:
        msgs = diags.messages()
        return bool(msgs) and "ended" in msgs[-1].status[0].message

    rosproc.wait_for(lambda: ended() or not node.alive(), 120.0, "the video's end")
    assert node.alive(), node.output()
    msgs = poses.messages()
    assert len(msgs) >= 10, node.output()
    assert {m.header.frame_id for m in msgs} == {"bed"}
    t = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in msgs])
    x = np.array([m.pose.position.x for m in msgs])
    y = np.array([m.pose.position.y for m in msgs])
    yaw = np.array([yaw_from_quaternion(m.pose.orientation.z, m.pose.orientation.w)
                    for m in msgs])
    # stamps: the play's start plus the frames' timestamps, so a whole number of frames apart
    frames_apart = (t - t[0]) * FPS
    np.testing.assert_allclose(frames_apart, np.round(frames_apart), atol=0.01)
    # on the bed: straight along x at the video's speed, so x - v t is one constant
    assert np.std(x - SPEED_M_S * t) < 0.002
    np.testing.assert_allclose(y, 0.3, atol=0.003)
    np.testing.assert_allclose(yaw, 0.0, atol=0.02)
    # the speed the poses carry, by a straight-line fit over every pose received. (The trial
    # metric takes the samples nearest its period boundaries: over this clip's one or two
    # periods, a frame dropped by the live player at a boundary moves it by up to 3 %. Its
    # accuracy is tested offline, on whole videos, in tests/unit/snake_control.)
    slope = float(np.polyfit(t, x, 1)[0])
    assert slope == pytest.approx(SPEED_M_S, rel=0.01)
    # diagnostics while it ran: the six markers seen, a frame rate, the frames counted
    running = [m.status[0] for m in diags.messages() if "ended" not in m.status[0].message]
    tracking = [s for s in running if s.message == "tracking"]
    assert tracking, [s.message for s in running]
    seen = [int(_values(s)["markers_seen"]) for s in tracking]
    assert max(seen) == 6 and min(seen) >= 4, seen  # a frame may miss one of the robot's
    # a rate needs two frames: a status sent between the first tracked frame and the second
    # (a loaded machine drops late frames in between) says 0, rightly
    rates = [(int(_values(s)["frames_tracked"]), float(_values(s)["frame_rate_hz"]))
             for s in tracking]
    assert all(rate > 0 for frames, rate in rates if frames >= 2), rates
    assert any(frames >= 2 for frames, _ in rates), rates
    last = _values(diags.messages()[-1].status[0])
    assert int(last["frames_tracked"]) + int(last["dropped_frames"]) == int(DURATION_S * FPS)
    assert int(last["frames_tracked"]) >= len(msgs)
    assert diags.messages()[-1].status[0].level == bytes([2])  # the device ended: ERROR


@pytest.mark.ros
def test_a_bad_setup_or_device_stops_the_node_at_start_in_one_line(tmp_path: Path,
                                                                   procs) -> None:
    setup = tmp_path / "tracking.yaml"
    sv.write_setup(setup)
    bad = procs.executable("tracker", "-p", f"setup:={setup}",
                           "-p", f"device:={tmp_path / 'absent.avi'}", label="no-video")
    assert bad.wait(60) == 2, bad.output()
    assert "absent.avi': no such file" in bad.stderr()
    text = setup.read_text(encoding="utf-8").replace("DICT_4X4_50", "DICT_9X9_50")
    (tmp_path / "bad.yaml").write_text(text, encoding="utf-8")
    worse = procs.executable("tracker", "-p", f"setup:={tmp_path / 'bad.yaml'}",
                             "-p", "device:=0", label="bad-setup")
    assert worse.wait(60) == 2, worse.output()
    lines = [ln for ln in worse.stderr().splitlines() if ln.strip()]
    assert len(lines) == 1 and "dictionary = 'DICT_9X9_50'" in lines[0], worse.output()
