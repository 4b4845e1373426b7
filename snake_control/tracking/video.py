"""Frames and their times from a video file or a camera (OpenCV's VideoCapture).

A file's frame times are its own timestamps (CAP_PROP_POS_MSEC of each frame), so a video with
a variable frame rate is timed right; a file without a frame rate is refused, since nothing
then says how far apart its frames are. A camera's frames are timed by the clock the caller
gives when each one is grabbed.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from snake_control.tracking.markers import import_cv2


class VideoError(ValueError):
    """A video or camera that cannot be read as one; the message is one line."""


@dataclass(frozen=True)
class Frame:
    """One image (BGR) and its time in the video (s)."""

    index: int
    t: float
    image: np.ndarray


def _is_device(device: str) -> bool:
    return re.fullmatch(r"\d+", device) is not None or device.startswith("/dev/")


class VideoFile:
    """A video file, read frame by frame with its timestamps."""

    def __init__(self, path: Path | str) -> None:
        cv2 = import_cv2()
        self.path = Path(path)
        if not self.path.is_file():
            raise VideoError(f"video = {str(self.path)!r}: no such file")
        self._cap: Any = cv2.VideoCapture(str(self.path))
        if not self._cap.isOpened():
            raise VideoError(f"video = {str(self.path)!r}: cannot be read as a video")
        self.fps = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
        if not (math.isfinite(self.fps) and self.fps > 0):
            self.close()
            raise VideoError(f"video = {str(self.path)!r}: no frame rate in the file "
                             f"(got {self.fps!r}); allowed is a video that states one")
        self.frame_count = max(0, int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0))
        self.width = int(self._cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        self.height = int(self._cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        self._pos_msec = cv2.CAP_PROP_POS_MSEC

    def frames(self) -> Iterator[Frame]:
        """Every frame in order; the time is the frame's timestamp (index / fps if none)."""
        index = 0
        while True:
            ok, image = self._cap.read()
            if not ok:
                break
            t = self._timestamp(index)
            yield Frame(index, t, image)
            index += 1
        if index == 0:
            raise VideoError(f"video = {str(self.path)!r}: not a single frame could be decoded")

    def _timestamp(self, index: int) -> float:
        msec = float(self._cap.get(self._pos_msec))
        nominal = index / self.fps
        # Some backends give the next frame's time after a read; the frame index says which
        if not math.isfinite(msec) or (index > 0 and msec <= 0.0):
            return nominal
        t = msec / 1000.0
        if abs(t - nominal - 1.0 / self.fps) < 0.25 / self.fps:
            return t - 1.0 / self.fps
        return t

    def close(self) -> None:
        self._cap.release()


def open_camera(device: str) -> Any:
    """A VideoCapture of a camera index ("0") or device path ("/dev/video0")."""
    cv2 = import_cv2()
    if not _is_device(device):
        raise VideoError(f"device = {device!r}: allowed is a camera index, a /dev/ path or a "
                         "video file")
    cap = cv2.VideoCapture(int(device) if device.isdigit() else device)
    if not cap.isOpened():
        raise VideoError(f"device = {device!r}: the camera cannot be opened")
    return cap


def is_camera(device: str) -> bool:
    """Whether `device` names a camera (an index or a /dev/ path) rather than a file."""
    return _is_device(device)
