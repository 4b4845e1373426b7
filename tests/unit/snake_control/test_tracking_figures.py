"""The motion diagram's content (tracking/figures.motion_diagram), checked against the synthetic
video's truth: the snapshots' times and centres, the scale bar, the distance, and time labels
that do not overlap at a short --every."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

pytest.importorskip("cv2", reason="the camera tracking needs OpenCV ('.[vision]')")

from snake_control.tracking.cli import track_video
from snake_control.tracking.figures import (
    LABEL_SPACING,
    motion_diagram,
    snapshot_indices,
    spaced_labels,
)
from snake_control.tracking.setup_file import load_setup
from tests.support.synthetic_video import oblique_camera


def _project(h: np.ndarray, xy: np.ndarray) -> np.ndarray:
    p = np.column_stack([xy, np.ones(len(xy))]) @ h.T
    return np.asarray(p[:, :2] / p[:, 2:3])


def test_the_snapshots_are_the_frames_nearest_each_multiple_of_every():
    times = [k * 0.05 for k in range(200)]  # 20 fps, 0 to 9.95 s
    assert snapshot_indices(times, 0.62, 2.0) == [12, 52, 92, 132, 172]
    assert snapshot_indices(times, 0.0, 0.02)[:3] == [0, 1, 2]  # no frame twice
    assert snapshot_indices(times, 9.0, 5.0) == [180]


def test_labels_keep_their_spacing_first_and_last_first():
    row = [(10.0 * k, 0.0) for k in range(10)]
    assert spaced_labels(row, 25.0) == [0, 3, 6, 9]
    assert spaced_labels(row, 5.0) == list(range(10))
    assert spaced_labels(row[:1], 25.0) == [0] and spaced_labels([], 25.0) == []


@pytest.mark.parametrize("every", [2.0, 4.0])
def test_the_motion_diagram_shows_the_true_centres_scale_and_distance(valve_run_video: Any,
                                                                    every: float) -> None:
    case = valve_run_video
    setup = load_setup(case.setup)
    tracks, tracker = track_video(case.video, setup, quiet=True)
    assert tracker.bed is not None
    picked = snapshot_indices([f.t for f in tracks], case.start_s, every)
    width = oblique_camera().width
    content = motion_diagram([(tracks[i].t, tracks[i]) for i in picked], tracker.bed, setup,
                             case.start_s, width)
    seen = [i for i in picked if tracks[i].com is not None]
    assert len(seen) >= len(picked) - 1  # at most a hidden frame among them
    # times: each a multiple of every from the start, to the frame
    for t, i in zip(content.times_s, seen, strict=True):
        assert t == pytest.approx(round(t / every) * every, abs=0.5 / case.fps)
        assert t == pytest.approx(case.truth.t[i] - case.start_s, abs=1e-6)
    # centres: the truth's (the mean of the markers) on the bed and in the image
    truth = (case.truth.head[seen] + case.truth.tail[seen]) / 2
    assert np.abs(np.array(content.centres_m) - truth).max() < 3e-3
    h = oblique_camera().plane_homography()
    assert np.abs(np.array(content.centres_px) - _project(h, truth)).max() < 3.0
    # the scale bar: 20 cm (the largest choice within a quarter of the bed's 1.2 m), drawn
    # where the camera sees 0 to 0.2 m along the bed's x axis
    assert content.scale_bar_m == 0.2
    ends = _project(h, np.array([[0.0, 0.0], [0.2, 0.0]]))
    assert np.abs(np.array(content.scale_bar_px) - ends).max() < 3.0
    assert content.distance_m == pytest.approx(float(np.linalg.norm(truth[-1] - truth[0])),
                                               abs=3e-3)
    assert content.distance_m > 0.01
    # labels: the first, none closer than the spacing, every unlabelled one near a labelled one
    spacing = LABEL_SPACING * width
    px = np.array(content.centres_px)
    assert content.labelled[0] == 0
    for a in content.labelled:
        for b in content.labelled:
            assert a == b or np.hypot(*(px[a] - px[b])) >= spacing
    for k in set(range(len(px))) - set(content.labelled):
        assert min(np.hypot(*(px[k] - px[j])) for j in content.labelled) < spacing
    if every == 2.0:  # a short every: the robot moves too little for a label at each snapshot
        assert len(content.labelled) < len(content.times_s)
    assert content.title == f"motion diagram: every {every:.0f} s"
    assert content.caption.endswith(f"{content.distance_m * 100:.1f} cm")
