"""From image pixels to the bed frame (x along the bed, y to its left, z up; metres).

Without a calibration the bed markers' centres give a homography from the image to the bed
plane: exact for points on the sand (a perspective view of a plane), blind to height. With a
calibration (intrinsics and distortion) solvePnP gives the camera's pose over the bed; a pixel
is then a ray, cut at the robot markers' height above the sand, so that height is corrected.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from snake_control.tracking.calibration import CameraCalibration


class BedMapping(Protocol):
    """Image pixels (n, 2) to bed points (n, 2) at a height, and bed points back to pixels."""

    def to_bed(self, pixels: np.ndarray, height_m: float = 0.0) -> np.ndarray: ...

    def to_image(self, bed_xy: np.ndarray, height_m: float = 0.0) -> np.ndarray: ...


def _apply(h: np.ndarray, pts: np.ndarray) -> np.ndarray:
    p = np.column_stack([pts, np.ones(len(pts))]) @ h.T
    return np.asarray(p[:, :2] / p[:, 2:3])


class HomographyBed:
    """The image-to-bed homography of the bed markers' centres (no calibration)."""

    def __init__(self, image_centres: np.ndarray, bed_xy: np.ndarray) -> None:
        cv2 = _cv2()
        h, _ = cv2.findHomography(np.asarray(image_centres, np.float64),
                                  np.asarray(bed_xy, np.float64), 0)
        if h is None:
            raise ValueError("the bed markers give no homography (are they on one line?)")
        self.H = np.asarray(h, dtype=float)
        self.H_inv = np.linalg.inv(self.H)

    def to_bed(self, pixels: np.ndarray, height_m: float = 0.0) -> np.ndarray:
        return _apply(self.H, np.asarray(pixels, dtype=float).reshape(-1, 2))

    def to_image(self, bed_xy: np.ndarray, height_m: float = 0.0) -> np.ndarray:
        return _apply(self.H_inv, np.asarray(bed_xy, dtype=float).reshape(-1, 2))


class CalibratedBed:
    """The camera's pose over the bed by solvePnP of the bed markers' centres (calibrated)."""

    def __init__(self, image_centres: np.ndarray, bed_xy: np.ndarray,
                 calibration: CameraCalibration) -> None:
        cv2 = _cv2()
        self.K, self.D = calibration.K, calibration.D
        obj = np.column_stack([np.asarray(bed_xy, float), np.zeros(len(bed_xy))])
        img = np.asarray(image_centres, np.float64).reshape(-1, 1, 2)
        ok, rvec, tvec = cv2.solvePnP(obj, img, self.K, self.D, flags=cv2.SOLVEPNP_IPPE)
        if not ok:
            raise ValueError("solvePnP found no camera pose from the bed markers")
        rvec, tvec = cv2.solvePnPRefineLM(obj, img, self.K, self.D, rvec, tvec)
        self.rvec, self.tvec = rvec, tvec
        self.R = np.asarray(cv2.Rodrigues(rvec)[0], dtype=float)
        self.t = np.asarray(tvec, dtype=float).ravel()
        #: The camera's centre in the bed frame.
        self.centre = -self.R.T @ self.t

    def to_bed(self, pixels: np.ndarray, height_m: float = 0.0) -> np.ndarray:
        cv2 = _cv2()
        pts = np.asarray(pixels, np.float64).reshape(-1, 1, 2)
        normal = np.asarray(cv2.undistortPoints(pts, self.K, self.D), float).reshape(-1, 2)
        rays = np.column_stack([normal, np.ones(len(normal))]) @ self.R  # R^T d, row-wise
        s = (height_m - self.centre[2]) / rays[:, 2]
        return np.asarray(self.centre[:2] + s[:, None] * rays[:, :2])

    def to_image(self, bed_xy: np.ndarray, height_m: float = 0.0) -> np.ndarray:
        cv2 = _cv2()
        xy = np.asarray(bed_xy, float).reshape(-1, 2)
        obj = np.column_stack([xy, np.full(len(xy), height_m)])
        img, _ = cv2.projectPoints(obj, self.rvec, self.tvec, self.K, self.D)
        return np.asarray(img, float).reshape(-1, 2)


def undistorted_centres(corners: dict[int, np.ndarray],
                        calibration: CameraCalibration | None) -> dict[int, np.ndarray]:
    """Each marker's centre: its diagonals' crossing, on undistorted corners if calibrated
    (the crossing is exact for a pinhole view only), given back in distorted pixels."""
    from snake_control.tracking.markers import quad_centre

    if calibration is None:
        return {k: quad_centre(c) for k, c in corners.items()}
    cv2 = _cv2()
    out = {}
    K, D = calibration.K, calibration.D
    for k, c in corners.items():
        flat = np.asarray(cv2.undistortPoints(c.reshape(-1, 1, 2), K, D, P=K), float)
        centre = quad_centre(flat.reshape(4, 2))
        # back to the distorted image, where to_bed expects pixels
        normal = np.linalg.solve(K, np.array([centre[0], centre[1], 1.0]))
        img, _ = cv2.projectPoints(normal.reshape(1, 1, 3), np.zeros(3), np.zeros(3), K, D)
        out[k] = np.asarray(img, float).reshape(2)
    return out


def _cv2() -> Any:
    from snake_control.tracking.markers import import_cv2

    return import_cv2()
