"""Bringup's output without ROS: the recorded path resampled, its speed, the CSV and the plot."""

from __future__ import annotations

import numpy as np
import pytest

from snake_control.bringup.csv_file import HEADER, write_csv
from snake_control.bringup.plot import write_plot
from snake_control.bringup.report import Recording, resample, speed_text, summary_line
from tests.support.figures import assert_drawn_figure

SPEED = 0.01  # m/s along +x, the body axis


def straight_recording(duration: float = 10.0, rate_hz: float = 50.0) -> Recording:
    """A robot sliding head first along +x: odometry and link poses as the recorder keeps them."""
    t = np.arange(0.0, duration + 1e-9, 1.0 / rate_hz)
    x = SPEED * t
    odom = np.column_stack([t, x, np.zeros_like(t)])
    links = np.linspace(-0.16, 0.16, 9)
    poses = np.stack([np.column_stack([xi + links, np.zeros(9)]) for xi in x])
    return Recording(odom=odom, pose_t=t, poses=poses)


def test_resample_puts_the_path_on_a_100_hz_grid_from_the_start() -> None:
    track = resample(straight_recording(), t0=1.0, t1=8.0)
    assert track.t[0] == 0.0 and track.t[-1] == pytest.approx(7.0)
    assert np.allclose(np.diff(track.t), 0.01)
    assert np.allclose(track.com[:, 0], SPEED * (1.0 + track.t))
    assert np.allclose(track.head[:, 0] - track.tail[:, 0], 0.32)
    assert track.moved_m == pytest.approx(0.07)


def test_the_speed_is_the_model_metric_of_the_track() -> None:
    track = resample(straight_recording(), t0=1.0)
    assert speed_text(track, period=2.0) == "1.000 cm/s"
    assert summary_line(track, 2.0) == ("ran 9.00 s: centre of mass moved 9.00 cm; "
                                        "undulation speed 1.000 cm/s")
    backwards = Recording(odom=straight_recording().odom, pose_t=straight_recording().pose_t,
                          poses=straight_recording().poses[:, ::-1])  # head where the tail was
    assert speed_text(resample(backwards, 1.0), 2.0) == "-1.000 cm/s"


def test_a_short_run_has_no_speed_and_an_empty_one_no_track() -> None:
    assert speed_text(resample(straight_recording(), 0.0, 5.0), 2.0).startswith(
        "not measurable (a run of 5 s is too short")
    empty = Recording(odom=np.empty((0, 3)), pose_t=np.empty(0), poses=np.empty((0, 9, 2)))
    with pytest.raises(ValueError, match="too little odometry"):
        resample(empty, 0.0)


def test_csv_and_plot_files(tmp_path) -> None:
    rec = straight_recording()
    track = resample(rec, 1.0)
    write_csv(tmp_path / "path.csv", track)
    lines = (tmp_path / "path.csv").read_text().splitlines()
    assert lines[0] == HEADER and len(lines) == 1 + len(track.t)
    assert np.allclose(np.loadtxt(tmp_path / "path.csv", delimiter=",", skiprows=1),
                       np.column_stack([track.t, track.com]))
    write_plot(tmp_path / "path.png", track, rec, 1.0, "a straight slide")
    assert_drawn_figure(tmp_path / "path.png")
