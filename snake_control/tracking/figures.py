"""The tracked run's figures: track.png (the path on the bed) and the motion diagram.

The motion diagram has the paper's Fig. 11 form: the robot's image every `every` seconds laid
over the first snapshot, each copy labelled with its time, with a scale bar and the distance
travelled. Each later snapshot gives the pixels of a band around its tracked tail-to-head
segment (where the robot is), brightness-matched to the first, latest on top. What the figure
shows (the snapshots' times and centres, which are labelled, the scale bar, the distance) is
`motion_diagram`, a pure function of the snapshots' tracks; `plot_motion_diagram` draws it.
At a short `--every` the robot moves a few millimetres between snapshots, so a label is drawn
only where it keeps LABEL_SPACING of the image's width from every label drawn (the first and
the last first); each snapshot keeps its dot.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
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
#: A time label keeps this fraction of the image's width from every other (a "12 s" label at
#: the figure's 10 pt is about 3 % of its 10-inch width).
LABEL_SPACING = 0.05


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


def snapshot_indices(times: Sequence[float], start: float, every: float) -> list[int]:
    """The frames nearest start, start + every, ... up to the last frame's time, in order."""
    t = np.asarray(times, float)
    out: list[int] = []
    k = 0
    while start + k * every <= t[-1] + 1e-9:
        i = int(np.argmin(np.abs(t - (start + k * every))))
        if i not in out:
            out.append(i)
        k += 1
    return out


@dataclass(frozen=True)
class MotionDiagram:
    """What the motion diagram shows, in the image's pixels where drawn.

    times_s: each snapshot's time from the start; centres_m / centres_px: where its centre was
    (snapshots without both markers are left out); labelled: the indices into those of the
    centres whose time is written; scale_bar_m and scale_bar_px (its two ends); distance_m:
    the centre's displacement from the first snapshot to the last.
    """

    times_s: list[float]
    centres_m: list[tuple[float, float]]
    centres_px: list[tuple[float, float]]
    labelled: list[int]
    scale_bar_m: float
    scale_bar_px: tuple[tuple[float, float], tuple[float, float]]
    distance_m: float
    every_s: float | None

    @property
    def title(self) -> str:
        return (f"motion diagram: every {self.every_s:.0f} s" if self.every_s is not None
                else "motion diagram")

    @property
    def caption(self) -> str:
        last = self.times_s[-1] if self.times_s else 0.0
        return (f"distance travelled by the centre in {last:.0f} s: "
                f"{self.distance_m * 100:.1f} cm")


def spaced_labels(px: Sequence[tuple[float, float]], spacing_px: float) -> list[int]:
    """Which points get a label: the first, the last, then each other in order that keeps
    spacing_px from every one chosen."""
    order = list(dict.fromkeys([0, len(px) - 1, *range(1, len(px) - 1)])) if px else []
    chosen: list[int] = []
    for i in order:
        if all(np.hypot(*np.subtract(px[i], px[j])) >= spacing_px for j in chosen):
            chosen.append(i)
    return sorted(chosen)


def motion_diagram(snapshots: Sequence[tuple[float, FrameTrack]], bed: BedMapping,
                   setup: TrackingSetup, start: float, width_px: int) -> MotionDiagram:
    """The motion diagram's content from (time, track) snapshots; no drawing."""
    seen = [(t - start, f.com) for t, f in snapshots if f.com is not None]
    centres_m = [(float(c[0]), float(c[1])) for _, c in seen]
    height = setup.robot_marker_height_m
    centres_px = ([(float(x), float(y)) for x, y in bed.to_image(np.array(centres_m), height)]
                  if centres_m else [])
    # scale bar along the bed's x axis, from its lowest-x, lowest-y bed marker corner
    bed_xy = np.array(list(setup.bed_markers.values()))
    bar = _scale_bar_m(float(np.ptp(bed_xy[:, 0])) or 1.0)
    x0, y0 = float(bed_xy[:, 0].min()), float(bed_xy[:, 1].min())
    ends = bed.to_image(np.array([[x0, y0], [x0 + bar, y0]]))
    distance = (float(np.linalg.norm(np.subtract(centres_m[-1], centres_m[0])))
                if len(centres_m) >= 2 else float("nan"))
    every = snapshots[1][0] - snapshots[0][0] if len(snapshots) > 1 else None
    return MotionDiagram([t for t, _ in seen], centres_m,
                         centres_px, spaced_labels(centres_px, LABEL_SPACING * width_px), bar,
                         ((float(ends[0, 0]), float(ends[0, 1])),
                          (float(ends[1, 0]), float(ends[1, 1]))), distance, every)


def plot_motion_diagram(snapshots: Sequence[tuple[float, np.ndarray, FrameTrack]],
                        bed: BedMapping, setup: TrackingSetup, start: float,
                        path: Path) -> MotionDiagram:
    """Fig. 11's form from (time, BGR image, track) snapshots taken every so many seconds;
    returns what it drew."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not snapshots:
        raise ValueError("no snapshot for the motion diagram: is the video shorter than --every?")
    composite = compose([(img, f) for _, img, f in snapshots], bed)
    h, w = composite.shape[:2]
    content = motion_diagram([(t, f) for t, _, f in snapshots], bed, setup, start, w)
    fig, ax = plt.subplots(figsize=(10, 10 * h / w + 0.6))
    ax.imshow(composite[:, :, ::-1] if composite.ndim == 3 else composite,
              cmap=None if composite.ndim == 3 else "gray")
    for k, (t, px) in enumerate(zip(content.times_s, content.centres_px, strict=True)):
        ax.plot(*px, "o", color="yellow", ms=4)
        if k in content.labelled:
            ax.annotate(f"{t:.0f} s", px, xytext=(0, -18), textcoords="offset points",
                        color="yellow", ha="center", fontsize=10, weight="bold")
    ends = np.array(content.scale_bar_px)
    ax.plot(ends[:, 0], ends[:, 1], "-", color="white", lw=4)
    ax.annotate(f"{content.scale_bar_m * 100:g} cm", ends.mean(axis=0), xytext=(0, 8),
                textcoords="offset points", color="white", ha="center", fontsize=10)
    ax.set_title(content.title, fontsize=11)
    ax.set_xlabel(content.caption)
    ax.set_xticks([])
    ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return content
