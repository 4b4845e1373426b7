"""Finding ArUco markers in an image: OpenCV's ArucoDetector, with sub-pixel corners.

A marker is returned as its four image corners (OpenCV's order: top-left, top-right,
bottom-right, bottom-left of the printed marker) and its centre, taken where the diagonals cross:
the image of a square's centre under a perspective view, which the corners' mean is not.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from snake_control.tracking.setup_file import SetupError, dictionary_size


def import_cv2() -> Any:
    """cv2, or a one-line error naming the extra that installs it."""
    try:
        import cv2
    except ImportError:
        raise SetupError("OpenCV is not installed: allowed is an install with the `vision` "
                         "extra (pip install '.[vision]', opencv-contrib-python-headless)") \
            from None
    if not hasattr(cv2, "aruco") or not hasattr(cv2.aruco, "ArucoDetector"):
        raise SetupError(f"OpenCV {cv2.__version__} has no cv2.aruco.ArucoDetector: allowed is "
                         "OpenCV 4.7 or later (opencv-contrib-python-headless)")
    return cv2


def aruco_dictionary(name: str) -> Any:
    """OpenCV's predefined dictionary of that name (checked by setup_file.dictionary_size)."""
    dictionary_size(name)
    cv2 = import_cv2()
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def quad_centre(corners: np.ndarray) -> np.ndarray:
    """Where the diagonals of the quadrilateral (4, 2) cross."""
    p0, p1, p2, p3 = (np.asarray(c, dtype=float) for c in corners)
    d1, d2 = p2 - p0, p3 - p1
    # p0 + s d1 = p1 + u d2
    a = np.column_stack([d1, -d2])
    try:
        s, _ = np.linalg.solve(a, p1 - p0)
    except np.linalg.LinAlgError:
        return np.asarray(np.asarray(corners, dtype=float).mean(axis=0))
    return np.asarray(p0 + s * d1)


class MarkerDetector:
    """ArUco markers of one dictionary: id -> corners (4, 2), in full-image pixels."""

    def __init__(self, dictionary: str) -> None:
        cv2 = import_cv2()
        self._cv2 = cv2
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        params.cornerRefinementWinSize = 3
        self._detector = cv2.aruco.ArucoDetector(aruco_dictionary(dictionary), params)

    def gray(self, image: np.ndarray) -> np.ndarray:
        if image.ndim == 2:
            return image
        return np.asarray(self._cv2.cvtColor(image, self._cv2.COLOR_BGR2GRAY))

    def detect(self, gray: np.ndarray,
               roi: tuple[int, int, int, int] | None = None) -> dict[int, np.ndarray]:
        """The markers in `gray` (or in its window roi = x0, y0, x1, y1): id -> corners."""
        x0, y0 = 0, 0
        if roi is not None:
            x0, y0, x1, y1 = roi
            gray = gray[y0:y1, x0:x1]
        corners, ids, _ = self._detector.detectMarkers(gray)
        found: dict[int, np.ndarray] = {}
        if ids is None:
            return found
        for marker_id, quad in zip(ids.ravel(), corners, strict=True):
            pts = np.asarray(quad, dtype=float).reshape(4, 2) + np.array([x0, y0])
            if int(marker_id) in found:  # the same id twice: neither can be trusted
                found[int(marker_id)] = np.full((4, 2), np.nan)
            else:
                found[int(marker_id)] = pts
        return {k: v for k, v in found.items() if np.isfinite(v).all()}
