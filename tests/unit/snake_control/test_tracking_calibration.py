"""The camera calibration: camera_calibration_parsers' YAML both ways, and the ChArUco fit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from snake_control.tracking.calibration import (
    CameraCalibration,
    load_calibration,
    write_calibration,
)
from snake_control.tracking.setup_file import SetupError

#: What ROS's camera_calibration writes (its ost.yaml), verbatim in layout.
ROS_FILE = """\
image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [430.2, 0.0, 306.7, 0.0, 431.1, 230.9, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.31, 0.09, 0.001, -0.002, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [340.1, 0.0, 300.2, 0.0, 0.0, 390.4, 228.5, 0.0, 0.0, 0.0, 1.0, 0.0]
"""


def test_a_ros_calibration_file_is_read(tmp_path: Path) -> None:
    path = tmp_path / "ost.yaml"
    path.write_text(ROS_FILE, encoding="utf-8")
    cal = load_calibration(path)
    assert (cal.width, cal.height, cal.name) == (640, 480, "narrow_stereo")
    assert cal.K[0, 0] == 430.2 and cal.K[1, 2] == 230.9
    assert cal.D.tolist() == [-0.31, 0.09, 0.001, -0.002, 0.0]


def test_a_written_file_reads_back_and_has_ross_layout(tmp_path: Path) -> None:
    K = np.array([[800.0, 0, 480], [0, 790.0, 270], [0, 0, 1]])
    cal = CameraCalibration(960, 540, K, np.array([0.01, -0.02, 0.0, 0.0, 0.003]), "bed")
    write_calibration(cal, tmp_path / "cam.yaml", "# a header")
    data = yaml.safe_load((tmp_path / "cam.yaml").read_text(encoding="utf-8"))
    assert set(data) == set(yaml.safe_load(ROS_FILE))
    assert data["projection_matrix"]["cols"] == 4
    back = load_calibration(tmp_path / "cam.yaml")
    np.testing.assert_array_equal(back.K, K)
    np.testing.assert_array_equal(back.D, cal.D)


@pytest.mark.parametrize(("edit", "says"), [
    (("image_width", 0), "image_width = 0"),
    (("distortion_model", "fisheye"), "distortion_model = 'fisheye'"),
    (("camera_matrix", {"rows": 3, "cols": 3, "data": [1, 2]}), "camera_matrix"),
    (("distortion_coefficients", {"rows": 1, "cols": 3, "data": [0, 0, 0]}),
     "distortion_coefficients has 3 numbers"),
])
def test_a_bad_calibration_is_refused_in_one_line(edit, says, tmp_path: Path) -> None:
    data = yaml.safe_load(ROS_FILE)
    data[edit[0]] = edit[1]
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    with pytest.raises(SetupError) as err:
        load_calibration(path)
    assert says in str(err.value) and "\n" not in str(err.value)


def test_calibrate_recovers_a_known_camera_from_charuco_views(tmp_path: Path, capsys) -> None:
    pytest.importorskip("cv2", reason="calibration needs OpenCV ('.[vision]')")
    from snake_control.tracking import cli
    from tests.support import synthetic_video as sv

    camera = sv.oblique_camera(960, 540)
    images = sv.charuco_views(tmp_path, camera, (7, 5), 0.03, 0.022)
    out = tmp_path / "cam.yaml"
    assert cli.main(["calibrate", *map(str, images), "--out", str(out)]) == 0
    cal = load_calibration(out)
    assert (cal.width, cal.height) == (960, 540)
    np.testing.assert_allclose(np.diag(cal.K)[:2], np.diag(camera.K)[:2], rtol=0.02)
    np.testing.assert_allclose(cal.K[:2, 2], camera.K[:2, 2], atol=10.0)
    assert "RMS reprojection error" in capsys.readouterr().out


def test_calibrate_refuses_images_without_a_board(tmp_path: Path, capsys) -> None:
    cv2 = pytest.importorskip("cv2", reason="calibration needs OpenCV ('.[vision]')")
    from snake_control.tracking import cli

    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((100, 100), 200, np.uint8))
    with pytest.raises(SystemExit) as exit_:
        cli.main(["calibrate", str(blank), "--out", str(tmp_path / "cam.yaml")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "0 of 1 images" in err
