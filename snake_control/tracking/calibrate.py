"""`snake-track calibrate`: a camera's intrinsics from images of a ChArUco board.

OpenCV's CharucoDetector finds the board's inner chessboard corners (interpolated from its
ArUco markers, so a board partly out of view still counts) and calibrateCamera fits the pinhole
model with plumb_bob distortion to them. An image with fewer than MIN_CORNERS corners is skipped;
fewer than MIN_IMAGES usable images is refused.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from snake_control.tracking.calibration import CameraCalibration
from snake_control.tracking.markers import aruco_dictionary, import_cv2

MIN_CORNERS = 6
MIN_IMAGES = 3


class CalibrationError(ValueError):
    """The images do not calibrate a camera; the message is one line."""


@dataclass(frozen=True)
class CalibrationResult:
    calibration: CameraCalibration
    rms_px: float
    images_used: int


def charuco_board(board: tuple[int, int], square_m: float, marker_m: float,
                  dictionary: str) -> Any:
    """OpenCV's CharucoBoard: `board` = (columns, rows) of squares."""
    if not 0 < marker_m < square_m:
        raise CalibrationError(f"--marker-m = {marker_m:g}: allowed is a marker side > 0 and "
                               f"smaller than the square's ({square_m:g} m)")
    cv2 = import_cv2()
    return cv2.aruco.CharucoBoard(board, square_m, marker_m, aruco_dictionary(dictionary))


def calibrate_charuco(images: Sequence[Path], board: tuple[int, int], square_m: float,
                      marker_m: float, dictionary: str) -> CalibrationResult:
    cv2 = import_cv2()
    charuco = charuco_board(board, square_m, marker_m, dictionary)
    detector = cv2.aruco.CharucoDetector(charuco)
    objects, points = [], []
    size: tuple[int, int] | None = None
    for path in images:
        image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if image is None:
            raise CalibrationError(f"image = {str(path)!r}: cannot be read as an image")
        if size is None:
            size = (int(image.shape[1]), int(image.shape[0]))
        elif size != (image.shape[1], image.shape[0]):
            raise CalibrationError(f"image = {str(path)!r}: {image.shape[1]} x "
                                   f"{image.shape[0]} px; allowed is the first image's size, "
                                   f"{size[0]} x {size[1]} px")
        corners, ids, _, _ = detector.detectBoard(image)
        if ids is None or len(ids) < MIN_CORNERS:
            continue
        obj, img = charuco.matchImagePoints(corners, ids)
        objects.append(np.asarray(obj, np.float32))
        points.append(np.asarray(img, np.float32))
    if len(objects) < MIN_IMAGES or size is None:
        raise CalibrationError(f"{len(objects)} of {len(images)} images show at least "
                               f"{MIN_CORNERS} corners of a {board[0]}x{board[1]} {dictionary} "
                               f"ChArUco board; allowed is at least {MIN_IMAGES}")
    rms, K, D, _, _ = cv2.calibrateCamera(objects, points, size, None, None)
    calibration = CameraCalibration(size[0], size[1], np.asarray(K, float),
                                    np.asarray(D, float).ravel()[:5])
    return CalibrationResult(calibration, float(rms), len(objects))
