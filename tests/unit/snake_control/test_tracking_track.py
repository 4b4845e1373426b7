"""The tracker on a synthetic video of a simulated run: positions, hidden frames, the speed.

The video (tests/support/synthetic_video.py) films the simulator's valve-drive run from an
oblique angle, with blur, noise, a lighting change and frames with a marker hidden; its truth
is the simulated links' centres, and the run's own speed from the simulator.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("cv2", reason="the camera tracking needs OpenCV ('.[vision]')")

from snake_control.tracking.calibration import load_calibration
from snake_control.tracking.measure import detect_start, measure
from snake_control.tracking.setup_file import load_setup
from snake_control.tracking.track import FrameTrack, RobotTracker
from snake_control.tracking.video import VideoFile
from tests.support import synthetic_video as sv

PERIOD_S = 2.0


def _track(video: Path, setup: Path) -> list[FrameTrack]:
    s = load_setup(setup)
    tracker = RobotTracker(s, load_calibration(s.camera) if s.camera else None)
    source = VideoFile(video)
    try:
        return [tracker.track(f.image, f.t) for f in source.frames()]
    finally:
        source.close()


@pytest.fixture(scope="module")
def tracked(valve_run_video: Any) -> list[FrameTrack]:
    return _track(valve_run_video.video, valve_run_video.setup)


def _rms_mm(got: list[tuple[float, float] | None], truth: np.ndarray) -> float:
    rows = [(g, t) for g, t in zip(got, truth, strict=True) if g is not None]
    err = np.array([np.subtract(g, t) for g, t in rows])
    return float(np.sqrt(np.mean(np.sum(err ** 2, axis=1)))) * 1000.0


def test_head_and_tail_are_within_3_mm_rms_of_the_truth(tracked, valve_run_video) -> None:
    truth = valve_run_video.truth
    assert len(tracked) == len(truth.t)
    np.testing.assert_allclose([f.t for f in tracked], truth.t, atol=1e-6)
    assert _rms_mm([f.head for f in tracked], truth.head) < 3.0
    assert _rms_mm([f.tail for f in tracked], truth.tail) < 3.0


def test_hidden_frames_are_empty_and_nearly_every_other_frame_is_tracked(
        tracked, valve_run_video) -> None:
    no_head = {i for i, f in enumerate(tracked) if f.head is None}
    no_tail = {i for i, f in enumerate(tracked) if f.tail is None}
    assert valve_run_video.hidden_head <= no_head
    assert valve_run_video.hidden_tail <= no_tail
    for i in no_head | no_tail:
        assert tracked[i].com is None and tracked[i].heading is None
    hidden = valve_run_video.hidden_head | valve_run_video.hidden_tail
    missed = (no_head | no_tail) - hidden  # a real detector misses a frame now and then
    assert len(missed) <= 0.03 * (len(tracked) - len(hidden)), sorted(missed)


def test_the_speed_is_the_simulated_runs_within_1_percent(tracked, valve_run_video) -> None:
    truth = valve_run_video.speed_m_s
    assert truth > 0.005  # the run moves head first
    given = measure(tracked, PERIOD_S, start=valve_run_video.start_s)
    assert given.speed_m_s == pytest.approx(truth, rel=0.01)
    detected = measure(tracked, PERIOD_S)
    assert abs(detected.start_s - valve_run_video.start_s) < 0.5
    assert detected.speed_m_s == pytest.approx(truth, rel=0.01)


def test_the_start_is_where_the_robot_first_moves(tracked, valve_run_video) -> None:
    start = detect_start(tracked)
    moving = [f for f in tracked if f.t > start + 0.5 and f.com is not None]
    still = [f for f in tracked if f.t <= valve_run_video.start_s and f.com is not None]
    first = np.array(still[0].com)
    assert all(np.linalg.norm(np.subtract(f.com, first)) < 0.002 for f in still)
    assert start >= valve_run_video.start_s - 1e-9
    assert np.linalg.norm(np.subtract(moving[0].com, first)) > 0.002


def test_a_reverse_run_is_negative(valve_run_video) -> None:
    """The same path played backwards moves tail first: the speed's sign follows."""
    truth = valve_run_video.truth
    tracks = [FrameTrack(t, tuple(h), tuple(tl)) for t, h, tl in
              zip(truth.t, truth.head[::-1], truth.tail[::-1], strict=True)]
    result = measure(tracks, PERIOD_S, start=0.0)
    assert result.speed_m_s is not None and result.speed_m_s < 0


def _straight_video(directory: Path, height_m: float) -> tuple[Path, sv.Camera, np.ndarray]:
    fps = 10.0
    camera = sv.oblique_camera()
    setup = {**sv.SETUP, "robot_marker_height_m": height_m}
    scene = sv.BedScene(camera, setup)
    run = sv.straight_run(0.05, 2.0, fps, x0=0.3, y0=0.2)
    run[:, :, 1] += np.linspace(0, 0.25, len(run))[:, None]  # across the bed too
    truth = sv.write_video(directory / "high.avi", scene, run, fps, sv.Effects())
    return directory / "high.avi", camera, truth.head


def test_a_calibration_corrects_the_markers_height(tmp_path: Path) -> None:
    """Markers 4 cm above the sand: the homography (no calibration) sees them where their
    ray meets the sand, a calibration puts them back under the camera's ray at 4 cm."""
    video, camera, head_truth = _straight_video(tmp_path, 0.04)
    camera.calibration_yaml(tmp_path / "cam.yaml")
    sv.write_setup(tmp_path / "plain.yaml", height_m=0.04)
    sv.write_setup(tmp_path / "calibrated.yaml", camera_file="cam.yaml", height_m=0.04)
    plain = _track(video, tmp_path / "plain.yaml")
    calibrated = _track(video, tmp_path / "calibrated.yaml")
    assert all(f.head is not None for f in calibrated)
    assert _rms_mm([f.head for f in calibrated], head_truth) < 3.0
    assert _rms_mm([f.head for f in plain], head_truth) > 10.0
