"""One frame in, the robot's head and tail on the bed out: the tracker the CLI and node share.

The camera stands still over the bed, so the bed's mapping is built from the bed markers'
centres averaged over every frame in which all of them are seen (the noise of one frame
averages out) and kept through frames where some are hidden. The robot's markers are looked
for near where they were last seen (a window around each, so a 1280 x 720 frame costs a
fraction of a full search) and in the whole frame when one was lost. A marker not seen gives
an empty head or tail: nothing is invented.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from snake_control.tracking.bed import (
    BedMapping,
    CalibratedBed,
    HomographyBed,
    undistorted_centres,
)
from snake_control.tracking.calibration import CameraCalibration
from snake_control.tracking.markers import MarkerDetector
from snake_control.tracking.setup_file import TrackingSetup

#: Frames between full-frame searches while the robot is found in its windows: the bed markers
#: are seen again there (a camera that was moved is noticed).
FULL_SEARCH_EVERY = 30
#: The window around a robot marker's last corners, in marker sides on each side.
WINDOW_SIDES = 1.5


@dataclass(frozen=True)
class FrameTrack:
    """The robot in one frame: time (s), head and tail on the bed (m) or None, and the markers
    seen: the robot's in this frame plus the bed's in the latest whole-frame search."""

    t: float
    head: tuple[float, float] | None
    tail: tuple[float, float] | None
    markers_seen: int = 0

    @property
    def heading(self) -> float | None:
        """Angle (rad) of the body axis from the tail marker to the head marker."""
        if self.head is None or self.tail is None:
            return None
        return math.atan2(self.head[1] - self.tail[1], self.head[0] - self.tail[0])

    @property
    def com(self) -> tuple[float, float] | None:
        """The centre: the mean of the robot's markers."""
        if self.head is None or self.tail is None:
            return None
        return ((self.head[0] + self.tail[0]) / 2.0, (self.head[1] + self.tail[1]) / 2.0)


class RobotTracker:
    """Feed frames in time order (`track`); the bed mapping builds itself from them."""

    def __init__(self, setup: TrackingSetup,
                 calibration: CameraCalibration | None = None) -> None:
        self.setup = setup
        self.calibration = calibration
        self.detector = MarkerDetector(setup.dictionary)
        self.bed: BedMapping | None = None
        self._bed_ids = sorted(setup.bed_markers)
        self._bed_xy = np.array([setup.bed_markers[i] for i in self._bed_ids])
        self._bed_sum = np.zeros((len(self._bed_ids), 2))
        self._bed_frames = 0
        self._last: dict[int, np.ndarray] = {}
        self._since_full = FULL_SEARCH_EVERY
        self._bed_seen = 0

    @property
    def bed_frames(self) -> int:
        """Frames in which every bed marker was seen so far."""
        return self._bed_frames

    def _update_bed(self, centres: dict[int, np.ndarray]) -> None:
        if not all(i in centres for i in self._bed_ids):
            return
        self._bed_sum += np.array([centres[i] for i in self._bed_ids])
        self._bed_frames += 1
        mean = self._bed_sum / self._bed_frames
        if self.calibration is None:
            self.bed = HomographyBed(mean, self._bed_xy)
        else:
            self.bed = CalibratedBed(mean, self._bed_xy, self.calibration)

    def _windows(self, shape: tuple[int, ...]) -> list[tuple[int, int, int, int]] | None:
        """A search window around each robot marker's last corners; None: search everything."""
        if self.bed is None or self._since_full >= FULL_SEARCH_EVERY:
            return None
        if not all(i in self._last for i in self.setup.robot_ids):
            return None
        h, w = shape[:2]
        out = []
        for i in self.setup.robot_ids:
            c = self._last[i]
            side = float(np.linalg.norm(c[0] - c[2])) / math.sqrt(2.0)
            pad = WINDOW_SIDES * side + 4.0
            x0, y0 = np.floor(c.min(axis=0) - pad).astype(int)
            x1, y1 = np.ceil(c.max(axis=0) + pad).astype(int)
            out.append((max(0, int(x0)), max(0, int(y0)), min(w, int(x1)), min(h, int(y1))))
        return out

    def track(self, image: np.ndarray, t: float) -> FrameTrack:
        """The robot in `image`, taken at `t` seconds."""
        gray = self.detector.gray(image)
        windows = self._windows(gray.shape)
        found: dict[int, np.ndarray] = {}
        if windows is not None:
            for roi in windows:
                found.update({k: v for k, v in self.detector.detect(gray, roi).items()
                              if k in self.setup.robot_ids})
            if not all(i in found for i in self.setup.robot_ids):
                windows = None  # lost one: look everywhere in this frame
        if windows is None:
            found = self.detector.detect(gray)
            self._since_full = 0
            self._bed_seen = sum(1 for i in found if i in self.setup.bed_markers)
        else:
            self._since_full += 1
        self._last = {i: found[i] for i in self.setup.robot_ids if i in found}
        centres = undistorted_centres(found, self.calibration)
        self._update_bed(centres)
        seen = self._bed_seen + sum(1 for i in found if i in self.setup.robot_ids)
        if self.bed is None:
            return FrameTrack(t, None, None, seen)
        height = self.setup.robot_marker_height_m
        head = tail = None
        if self.setup.head_id in centres:
            head = _pair(self.bed.to_bed(centres[self.setup.head_id], height)[0])
        if self.setup.tail_id in centres:
            tail = _pair(self.bed.to_bed(centres[self.setup.tail_id], height)[0])
        return FrameTrack(t, head, tail, seen)


def _pair(p: np.ndarray) -> tuple[float, float]:
    return float(p[0]), float(p[1])
