"""`snake-track VIDEO --setup --out`: the files, the JSON summary, the motion diagram, and a
one-line refusal (exit 2) for what cannot be measured."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path
from typing import Any

import pytest
import yaml

pytest.importorskip("cv2", reason="the camera tracking needs OpenCV ('.[vision]')")

from snake_control.tracking import cli
from snake_control.tracking.track_csv import COLUMNS
from tests.support.figures import assert_drawn_figure


@pytest.fixture(scope="module")
def tracked_dir(valve_run_video: Any, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("snake-track-out")


def _run(capsys, *args: str) -> tuple[int, str, str]:
    try:
        code = cli.main(list(args))
    except SystemExit as exc:
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_track_writes_the_csv_the_plot_the_figure_and_the_json(
        valve_run_video: Any, tracked_dir: Path, capsys) -> None:
    fig = tracked_dir / "fig.png"
    code, out, err = _run(capsys, str(valve_run_video.video), "--setup",
                          str(valve_run_video.setup), "--out", str(tracked_dir), "--json",
                          "--start", str(valve_run_video.start_s), "--motion-diagram",
                          str(fig), "--every", "2")
    assert code == 0, err
    summary = json.loads(out)
    n = len(valve_run_video.truth.t)
    hidden = valve_run_video.hidden_head | valve_run_video.hidden_tail
    assert summary["frames"] == n
    assert n - len(hidden) - 0.03 * n <= summary["tracked"] <= n - len(hidden)
    assert summary["speed_m_s"] == pytest.approx(valve_run_video.speed_m_s, rel=0.01)
    assert summary["duration_s"] == pytest.approx(n / valve_run_video.fps
                                                  - 1 / valve_run_video.fps
                                                  - valve_run_video.start_s)
    assert 0.5 * summary["speed_m_s"] * summary["duration_s"] < summary["distance_m"]
    with open(tracked_dir / "track.csv", newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == COLUMNS
    body = rows[1:]
    assert len(body) == n
    for i in valve_run_video.hidden_head:  # hidden: empty, not invented
        assert body[i][1:3] == ["", ""] and body[i][5:] == ["", "", ""]
        assert body[i][3] != ""  # the tail was seen
    for name in ("track.png", "fig.png"):
        assert_drawn_figure(tracked_dir / name)
    # progress on stderr, every 2 s of wall time and always once at the end
    assert re.search(rf"^snake-track: frame {n}(/{n})? \(t = ", err, re.M), err


def test_the_start_is_found_from_the_first_motion(valve_run_video: Any, tmp_path: Path,
                                                  capsys) -> None:
    code, out, err = _run(capsys, str(valve_run_video.video), "--setup",
                          str(valve_run_video.setup), "--out", str(tmp_path), "--json",
                          "--quiet")
    assert code == 0, err
    summary = json.loads(out)
    assert err == ""
    assert valve_run_video.start_s <= summary["start_s"] < valve_run_video.start_s + 0.5
    assert summary["speed_m_s"] == pytest.approx(valve_run_video.speed_m_s, rel=0.01)


def _refused(capsys, *args: str) -> str:
    code, _, err = _run(capsys, *args)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def test_what_cannot_be_measured_is_refused_in_one_line(valve_run_video: Any, tmp_path: Path,
                                                        capsys) -> None:
    setup = str(valve_run_video.setup)
    not_video = tmp_path / "notes.avi"
    not_video.write_text("not a video\n", encoding="utf-8")
    line = _refused(capsys, str(not_video), "--setup", setup, "--out", str(tmp_path))
    assert "cannot be read as a video" in line and "notes.avi" in line
    line = _refused(capsys, str(tmp_path / "absent.avi"), "--setup", setup, "--out",
                    str(tmp_path))
    assert "no such file" in line
    # a setup naming a bed marker the video does not show
    data = yaml.safe_load(valve_run_video.setup.read_text(encoding="utf-8"))
    data["bed_markers"][14] = data["bed_markers"].pop(13)
    other = tmp_path / "other.yaml"
    other.write_text(yaml.safe_dump(data), encoding="utf-8")
    line = _refused(capsys, str(valve_run_video.video), "--setup", str(other), "--out",
                    str(tmp_path), "--quiet")
    assert "bed markers [10, 11, 12, 14] are never all seen" in line
    data["dictionary"] = "DICT_3X3_50"
    other.write_text(yaml.safe_dump(data), encoding="utf-8")
    line = _refused(capsys, str(valve_run_video.video), "--setup", str(other), "--out",
                    str(tmp_path))
    assert "dictionary = 'DICT_3X3_50'" in line
    line = _refused(capsys, str(valve_run_video.video), "--setup", setup, "--out",
                    str(tmp_path), "--period", "-2")
    assert "--period = '-2': allowed is a number > 0 s" in line
    assert not (tmp_path / "track.csv").exists()  # nothing written for a refused run


@pytest.mark.parametrize("rate", [0.0, float("nan")])
def test_a_video_without_a_frame_rate_is_refused_in_one_line(
        valve_run_video: Any, tmp_path: Path, capsys, monkeypatch, rate: float) -> None:
    """A container that states no rate (FFmpeg's backend fills one in for AVI and MJPEG, so the
    capture is made to read one as a backend without a rate would: 0 or NaN)."""
    import cv2

    real = cv2.VideoCapture

    class NoRate:
        """OpenCV's capture of the file, its frame rate read as `rate`."""

        def __init__(self, *args: Any) -> None:
            self.cap = real(*args)

        def get(self, prop: int) -> float:
            return rate if prop == cv2.CAP_PROP_FPS else float(self.cap.get(prop))

        def __getattr__(self, name: str) -> Any:
            return getattr(self.cap, name)

    monkeypatch.setattr(cv2, "VideoCapture", NoRate)
    line = _refused(capsys, str(valve_run_video.video), "--setup", str(valve_run_video.setup),
                    "--out", str(tmp_path / "out"), "--quiet")
    assert f"video = {str(valve_run_video.video)!r}: no frame rate in the file" in line
    assert f"(got {rate!r}); allowed is a video that states one" in line
    assert not (tmp_path / "out").exists()  # refused before anything is written
