"""The tracked run's figures: track.png (the path on the bed) and the motion diagram.

The motion diagram has the paper's Fig. 11 form: the robot's image every `every` seconds laid
over the first snapshot, each copy labelled with its time, with a scale bar and the distance
travelled. Each later snapshot gives the pixels of a band around its tracked tail-to-head
segment (where the robot is), brightness-matched to the first, latest on top.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from snake_control.tracking.bed import BedMapping
from snake_control.tracking.setup_file import TrackingSetup
from snake_control.tracking.track import FrameTrack

#: The band pasted from each snapshot: this far (m) to either side of the tail-to-head line
#: (the body's undulation) and beyond its ends (the markers and the links outside them).
BAND_HALF_WIDTH_M = 0.07
BAND_END_M = 0.05
SCALE_BAR_CHOICES_M = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)


def _series(tracks: Sequence[FrameTrack], name: str) -> np.ndarray:
    rows = [getattr(f, name) or (np.nan, np.nan) for f in tracks]
    return np.array(rows, dtype=float).reshape(-1, 2)


def plot_track(tracks: Sequence[FrameTrack], setup: TrackingSetup, path: Path,
               title: str = "") -> None:
    """The head, tail and centre paths on the bed, the bed markers and the bed's outline."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5))
    bed = np.array(list(setup.bed_markers.values()))
    ax.plot(bed[:, 0], bed[:, 1], "ks", ms=6, label="bed markers")
    for name, style in (("tail", "C0-"), ("head", "C3-"), ("com", "k-")):
        xy = _series(tracks, name)
        ax.plot(xy[:, 0], xy[:, 1], style, lw=1.0 if name != "com" else 1.8, label=name)
    com = _series(tracks, "com")
    good = np.isfinite(com).all(axis=1)
    if good.any():
        first, last = com[good][0], com[good][-1]
        ax.plot(*first, "go", label="start")
        ax.plot(*last, "ro", label="end")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, along the bed)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or "tracked path on the bed")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _scale_bar_m(span_m: float) -> float:
    fitting = [s for s in SCALE_BAR_CHOICES_M if s <= span_m / 4.0]
    return fitting[-1] if fitting else SCALE_BAR_CHOICES_M[0]


def robot_band(track: FrameTrack, bed: BedMapping, shape: tuple[int, ...]) -> np.ndarray:
    """A boolean image mask of the band around the track's tail-to-head segment."""
    import cv2

    mask = np.zeros(shape[:2], np.uint8)
    if track.head is None or track.tail is None:
        return mask.astype(bool)
    tail, head = np.array(track.tail), np.array(track.head)
    axis = (head - tail) / max(float(np.linalg.norm(head - tail)), 1e-9)
    side = np.array([-axis[1], axis[0]]) * BAND_HALF_WIDTH_M
    a, b = tail - axis * BAND_END_M, head + axis * BAND_END_M
    quad = bed.to_image(np.array([a + side, b + side, b - side, a - side]))
    cv2.fillConvexPoly(mask, np.round(quad).astype(np.int32), 1)
    return mask.astype(bool)


def compose(snapshots: Sequence[tuple[np.ndarray, FrameTrack]], bed: BedMapping) -> np.ndarray:
    """The first snapshot with each later one's robot band pasted on it, latest on top."""
    first = np.asarray(snapshots[0][0])
    out = first.copy()
    level = float(first.mean()) or 1.0
    for image, track in snapshots[1:]:
        gain = level / (float(np.asarray(image).mean()) or 1.0)
        mask = robot_band(track, bed, first.shape)
        matched = np.clip(np.asarray(image, np.float32) * gain, 0, 255).astype(np.uint8)
        out[mask] = matched[mask]
    return np.asarray(out)


def plot_motion_diagram(snapshots: Sequence[tuple[float, np.ndarray, FrameTrack]],
                        bed: BedMapping, setup: TrackingSetup, start: float,
                        path: Path) -> None:
    """Fig. 11's form from (time, BGR image, track) snapshots taken every so many seconds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not snapshots:
        raise ValueError("no snapshot for the motion diagram: is the video shorter than --every?")
    composite = compose([(img, f) for _, img, f in snapshots], bed)
    h, w = composite.shape[:2]
    fig, ax = plt.subplots(figsize=(10, 10 * h / w + 0.6))
    ax.imshow(composite[:, :, ::-1] if composite.ndim == 3 else composite,
              cmap=None if composite.ndim == 3 else "gray")
    height = setup.robot_marker_height_m
    coms = []
    for t, _, f in snapshots:
        if f.com is None:
            continue
        coms.append(f.com)
        px = bed.to_image(np.array([f.com]), height)[0]
        ax.annotate(f"{t - start:.0f} s", px, xytext=(0, -18), textcoords="offset points",
                    color="yellow", ha="center", fontsize=10, weight="bold")
        ax.plot(*px, "o", color="yellow", ms=4)
    # scale bar along the bed's x axis, below its first bed marker's row
    bed_xy = np.array(list(setup.bed_markers.values()))
    span = float(np.ptp(bed_xy[:, 0])) or 1.0
    bar = _scale_bar_m(span)
    x0, y0 = float(bed_xy[:, 0].min()), float(bed_xy[:, 1].min())
    ends = bed.to_image(np.array([[x0, y0], [x0 + bar, y0]]))
    ax.plot(ends[:, 0], ends[:, 1], "-", color="white", lw=4)
    ax.annotate(f"{bar * 100:g} cm", ends.mean(axis=0), xytext=(0, 8),
                textcoords="offset points", color="white", ha="center", fontsize=10)
    distance = (float(np.linalg.norm(np.subtract(coms[-1], coms[0])))
                if len(coms) >= 2 else float("nan"))
    last_t = snapshots[-1][0] - start
    ax.set_title(f"motion diagram: every {snapshots[1][0] - snapshots[0][0]:.0f} s"
                 if len(snapshots) > 1 else "motion diagram", fontsize=11)
    ax.set_xlabel(f"distance travelled by the centre in {last_t:.0f} s: {distance * 100:.1f} cm")
    ax.set_xticks([])
    ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
