"""Synthetic videos of the robot on the sand bed, with the truth, for the tracking's tests.

A pinhole camera (known K, pose; no distortion) looks at the bed from an oblique angle: the bed
plane's image is a known homography. The bed is a sand-like texture with the setup's four bed
markers printed on it; the robot is a grey band through its link centroids with the head and
tail markers on its first and last links, moving along a path the caller gives (the simulator's
link poses of a valve-drive run, or a straight line). Optional: blur, sensor noise, a lighting
change, frames with a marker hidden. The truth is each frame's head and tail centre on the bed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

#: The bed's texture: resolution (m per pixel) and extent (m) around the bed markers.
TEXTURE_M_PER_PX = 0.001
TEXTURE_MARGIN_M = 0.2
SETUP: dict[str, Any] = {
    "dictionary": "DICT_4X4_50",
    "robot_markers": {"head": 0, "tail": 1},
    "robot_marker_size_m": 0.04,
    "robot_marker_height_m": 0.0,
    "bed_markers": {10: [0.0, 0.0], 11: [1.2, 0.0], 12: [1.2, 0.6], 13: [0.0, 0.6]},
    "bed_marker_size_m": 0.05,
    "camera": "",
}


def _cv2() -> Any:
    import cv2

    return cv2


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: intrinsics K, world-to-camera rotation R and translation t."""

    width: int
    height: int
    K: np.ndarray
    R: np.ndarray
    t: np.ndarray

    @classmethod
    def looking_at(cls, width: int, height: int, eye: tuple[float, float, float],
                   target: tuple[float, float, float], focal_px: float) -> Camera:
        eye_v, target_v = np.array(eye, float), np.array(target, float)
        z = target_v - eye_v
        z /= np.linalg.norm(z)
        x = np.cross(z, [0.0, 0.0, 1.0])  # image right: horizontal
        x /= np.linalg.norm(x)
        y = np.cross(z, x)  # image down
        R = np.vstack([x, y, z])
        K = np.array([[focal_px, 0, width / 2.0], [0, focal_px, height / 2.0], [0, 0, 1.0]])
        return cls(width, height, K, R, -R @ eye_v)

    def plane_homography(self, height_m: float = 0.0) -> np.ndarray:
        """Bed (x, y) at z = height_m to image pixels."""
        r = self.R
        return np.asarray(self.K @ np.column_stack([r[:, 0], r[:, 1],
                                                   self.t + height_m * r[:, 2]]))

    def calibration_yaml(self, path: Path) -> None:
        """The camera's calibration in camera_calibration_parsers' layout (no distortion)."""
        def block(m: np.ndarray) -> dict[str, Any]:
            return {"rows": m.shape[0], "cols": m.shape[1], "data": [float(v) for v in m.ravel()]}

        data = {"image_width": self.width, "image_height": self.height,
                "camera_name": "synthetic", "camera_matrix": block(self.K),
                "distortion_model": "plumb_bob",
                "distortion_coefficients": block(np.zeros((1, 5))),
                "rectification_matrix": block(np.eye(3)),
                "projection_matrix": block(np.hstack([self.K, np.zeros((3, 1))]))}
        path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")


def oblique_camera(width: int = 960, height: int = 540) -> Camera:
    """The tests' camera: above the bed's near long side, looking about 60 degrees down, the
    bed filling most of the frame."""
    return Camera.looking_at(width, height, (0.6, -0.35, 1.05), (0.6, 0.3, 0.0),
                             focal_px=0.75 * width)


@dataclass
class Effects:
    """What makes the video harder: blur, noise, lighting, hidden markers."""

    blur_sigma_px: float = 0.8
    noise_sigma: float = 4.0
    #: Frame index -> brightness gain (1: none); between given frames it ramps.
    lighting: Callable[[int], float] = lambda i: 1.0
    #: Frame indices where the head or the tail marker is not drawn.
    hide_head: set[int] = field(default_factory=set)
    hide_tail: set[int] = field(default_factory=set)
    seed: int = 7


@dataclass(frozen=True)
class Truth:
    """Each frame's time (s) and the head's and tail's centres on the bed (m)."""

    t: np.ndarray
    head: np.ndarray
    tail: np.ndarray


def _marker_patch(dictionary: Any, marker_id: int, cells_px: int = 10) -> np.ndarray:
    """The marker (6 x 6 cells for a 4x4 dictionary) with one white cell of quiet zone."""
    cv2 = _cv2()
    bits = dictionary.markerSize + 2
    inner = cv2.aruco.generateImageMarker(dictionary, marker_id, bits * cells_px)
    return np.asarray(cv2.copyMakeBorder(inner, cells_px, cells_px, cells_px, cells_px,
                                         cv2.BORDER_CONSTANT, value=255))


def _patch_to_local(patch_px: int, side_m: float, border_px: int) -> np.ndarray:
    """Patch pixels to the marker's own frame (m; its centre at 0, y up)."""
    k = side_m / (patch_px - 2 * border_px)
    c = (patch_px - 1) / 2.0
    return np.array([[k, 0, -k * c], [0, -k, k * c], [0, 0, 1.0]])


def _pose(x: float, y: float, theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, x], [s, c, y], [0, 0, 1.0]])


class BedScene:
    """The static bed image and the robot drawn on it, frame by frame."""

    def __init__(self, camera: Camera, setup: dict[str, Any] | None = None,
                 seed: int = 3) -> None:
        cv2 = _cv2()
        self.camera = camera
        self.setup = dict(setup or SETUP)
        self.dictionary = cv2.aruco.getPredefinedDictionary(
            getattr(cv2.aruco, self.setup["dictionary"]))
        bed = np.array(list(self.setup["bed_markers"].values()), float)
        lo = bed.min(axis=0) - TEXTURE_MARGIN_M
        hi = bed.max(axis=0) + TEXTURE_MARGIN_M
        size = np.ceil((hi - lo) / TEXTURE_M_PER_PX).astype(int)
        rng = np.random.default_rng(seed)
        # sand: fine grain over coarse ripples
        grain = cv2.GaussianBlur(rng.normal(0, 1, (size[1], size[0])).astype(np.float32),
                                 (0, 0), 1.2)
        coarse = cv2.GaussianBlur(rng.normal(0, 1, (size[1], size[0])).astype(np.float32),
                                  (0, 0), 12)
        xs = np.arange(size[0])[None, :] * TEXTURE_M_PER_PX
        ripples = np.sin(2 * np.pi * xs / 0.035 + 3 * coarse)
        base = 170 + 25 * grain / grain.std() + 12 * ripples + 30 * coarse / coarse.std()
        texture = np.clip(np.stack([base * 0.80, base * 0.92, base], axis=2), 0, 255)
        # texture pixel -> bed (y up), then bed -> image
        bed_from_tex = np.array([[TEXTURE_M_PER_PX, 0, lo[0]],
                                 [0, -TEXTURE_M_PER_PX, hi[1]], [0, 0, 1.0]])
        self._texture = texture.astype(np.uint8)
        self._bed_from_tex = bed_from_tex
        self.background = np.asarray(cv2.warpPerspective(
            self._texture, camera.plane_homography() @ bed_from_tex,
            (camera.width, camera.height), flags=cv2.INTER_AREA, borderValue=(60, 60, 60)))
        for marker_id, (x, y) in self.setup["bed_markers"].items():
            self._paste_marker(self.background, int(marker_id), x, y, 0.0,
                               self.setup["bed_marker_size_m"], 0.0)

    def _paste_marker(self, image: np.ndarray, marker_id: int, x: float, y: float,
                      theta: float, side_m: float, height_m: float) -> None:
        cv2 = _cv2()
        patch = _marker_patch(self.dictionary, marker_id)
        n = patch.shape[0]
        border = n // (self.dictionary.markerSize + 4)
        h = (self.camera.plane_homography(height_m) @ _pose(x, y, theta)
             @ _patch_to_local(n, side_m, border))
        corners = np.array([[0, 0, 1], [n - 1, 0, 1], [n - 1, n - 1, 1], [0, n - 1, 1]], float)
        img = corners @ h.T
        img = img[:, :2] / img[:, 2:]
        x0, y0 = np.floor(img.min(axis=0)).astype(int) - 2
        x1, y1 = np.ceil(img.max(axis=0)).astype(int) + 2
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = min(x1, image.shape[1]), min(y1, image.shape[0])
        if x1 <= x0 or y1 <= y0:
            return
        shift = np.array([[1, 0, -x0], [0, 1, -y0], [0, 0, 1.0]]) @ h
        size = (int(x1 - x0), int(y1 - y0))
        warped = cv2.warpPerspective(patch, shift, size, flags=cv2.INTER_LINEAR)
        mask = cv2.warpPerspective(np.ones_like(patch, np.float32), shift, size,
                                   flags=cv2.INTER_LINEAR)[:, :, None]
        roi = image[y0:y1, x0:x1].astype(np.float32)
        image[y0:y1, x0:x1] = (roi * (1 - mask) + warped[:, :, None] * mask).astype(np.uint8)

    def render(self, links: np.ndarray, *, hide_head: bool = False,
               hide_tail: bool = False) -> np.ndarray:
        """The bed with the robot: links (9, 3) = x, y, theta of each link, tail first."""
        cv2 = _cv2()
        image = self.background.copy()
        height = self.setup["robot_marker_height_m"]
        band = links[:, :2] @ np.eye(2)
        pts = np.column_stack([band, np.ones(len(band))]) @ self.camera.plane_homography().T
        pts = pts[:, :2] / pts[:, 2:]
        cv2.polylines(image, [np.round(pts * 16).astype(np.int32)], False, (95, 95, 100),
                      thickness=26, lineType=cv2.LINE_AA, shift=4)
        side = self.setup["robot_marker_size_m"]
        ids = self.setup["robot_markers"]
        for role, link, hidden in (("tail", links[0], hide_tail), ("head", links[-1], hide_head)):
            if not hidden:
                x, y, theta = (float(v) for v in link)
                self._paste_marker(image, ids[role], x, y, theta, side, height)
        return np.asarray(image)


def write_video(path: Path, scene: BedScene, link_poses: Iterable[np.ndarray], fps: float,
                effects: Effects | None = None) -> Truth:
    """Render one frame per entry of `link_poses` ((9, 3) each) into an MJPG .avi at `fps`."""
    cv2 = _cv2()
    fx = effects or Effects()
    rng = np.random.default_rng(fx.seed)
    shape = (scene.camera.height, scene.camera.width, 3)
    # sensor noise: a few fields, cycled (drawing a new one per frame costs more than the rest)
    noise = [rng.normal(0, fx.noise_sigma, shape).astype(np.int16) for _ in range(5)]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps,
                             (scene.camera.width, scene.camera.height))
    assert writer.isOpened(), f"cannot write {path}"
    heads, tails = [], []
    try:
        for i, links in enumerate(link_poses):
            image = scene.render(links, hide_head=i in fx.hide_head,
                                 hide_tail=i in fx.hide_tail)
            if fx.blur_sigma_px > 0:
                image = cv2.GaussianBlur(image, (0, 0), fx.blur_sigma_px)
            gain = fx.lighting(i)
            if gain != 1.0:
                image = cv2.convertScaleAbs(image, alpha=gain)
            if fx.noise_sigma > 0:
                image = np.clip(image + noise[i % len(noise)], 0, 255).astype(np.uint8)
            writer.write(image)
            heads.append(links[-1, :2])
            tails.append(links[0, :2])
    finally:
        writer.release()
    n = len(heads)
    return Truth(np.arange(n) / fps, np.array(heads), np.array(tails))


def still_video(path: Path, frames: int = 10, fps: float = 10.0) -> Path:
    """A short video of the bed with the robot standing still (for a node that needs one)."""
    scene = BedScene(oblique_camera(480, 270))
    run = straight_run(0.0, frames / fps, fps)
    write_video(path, scene, run, fps, Effects(blur_sigma_px=0.0, noise_sigma=0.0))
    return path


def place(link_poses: np.ndarray, x: float, y: float, heading: float = 0.0) -> np.ndarray:
    """Move a run's link poses (n, 9, 3) so its first centre is at (x, y), turned by heading."""
    first = link_poses[0, :, :2].mean(axis=0)
    c, s = math.cos(heading), math.sin(heading)
    rot = np.array([[c, -s], [s, c]])
    out = link_poses.copy()
    out[:, :, :2] = (link_poses[:, :, :2] - first) @ rot.T + (x, y)
    out[:, :, 2] += heading
    return np.asarray(out)


def frames_at(link_poses: np.ndarray, sample_dt: float, fps: float, lead_s: float,
              duration_s: float) -> np.ndarray:
    """The link poses at each frame time k / fps: the first pose for `lead_s` (the robot
    still before its gait starts), then the run's, by the nearest sample."""
    n = round(duration_s * fps)
    out = []
    for k in range(n):
        run_t = max(0.0, k / fps - lead_s)
        out.append(link_poses[min(len(link_poses) - 1, round(run_t / sample_dt))])
    return np.array(out)


def straight_run(speed_m_s: float, duration_s: float, fps: float, x0: float = 0.3,
                 y0: float = 0.3, link_m: float = 0.05, period_s: float = 1.0,
                 surge_m: float = 0.0, sway_m: float = 0.0) -> np.ndarray:
    """A rigid straight robot of 9 links along +x moving at `speed_m_s`: (n, 9, 3). With a surge
    (along x) and a sway (along y) of those amplitudes at `period_s`, as a gait's centre has:
    over whole periods both leave the displacement along the axis speed x time, exactly."""
    n = round(duration_s * fps)
    offsets = (np.arange(9) - 4) * link_m
    out = np.zeros((n, 9, 3))
    for k in range(n):
        phase = 2 * np.pi * k / fps / period_s
        out[k, :, 0] = x0 + speed_m_s * k / fps + surge_m * np.sin(phase) + offsets
        out[k, :, 1] = y0 + sway_m * np.sin(phase + 1.0)
    return out


def write_setup(path: Path, camera_file: str = "", height_m: float = 0.0) -> dict[str, Any]:
    setup = {**SETUP, "camera": camera_file, "robot_marker_height_m": height_m}
    path.write_text(yaml.safe_dump(setup, sort_keys=False), encoding="utf-8")
    return setup


@dataclass(frozen=True)
class VideoCase:
    """A rendered video, its setup file and its truth."""

    video: Path
    setup: Path
    truth: Truth
    fps: float
    #: When the gait starts in the video (s): the robot stands still before.
    start_s: float
    hidden_head: frozenset[int]
    hidden_tail: frozenset[int]
    #: The run's own speed (snake_sim: its body's centre of mass, the model's metric).
    speed_m_s: float


#: The valve-drive video of the tests: 0.55 MPa forward, 5 periods after a still lead-in.
VALVE_PRESSURE_MPA = 0.55
VALVE_RUN_S = 10.0
VALVE_LEAD_S = 0.6
VALVE_FPS = 20.0


def valve_run_video(directory: Path, *, width: int = 960, height: int = 540) -> VideoCase:
    """The simulator's valve-drive run (its link poses) filmed by the oblique camera, with
    blur, noise, a lighting change at half time and frames where a marker is hidden."""
    from snake_sim.simulate import SAMPLE_DT, run_valves

    directory.mkdir(parents=True, exist_ok=True)
    run = run_valves(VALVE_PRESSURE_MPA, VALVE_RUN_S, "forward")
    poses = place(run.link_poses, 0.35, 0.3)
    # the last frame at the run's end: the tracker's window is the simulation's
    frames = frames_at(poses, SAMPLE_DT, VALVE_FPS, VALVE_LEAD_S,
                       VALVE_LEAD_S + VALVE_RUN_S + 1.0 / VALVE_FPS)
    n = len(frames)
    hide_head = set(range(n // 3, n // 3 + 5))
    hide_tail = {2 * n // 3, 2 * n // 3 + 1}

    def lighting(i: int) -> float:  # the sun goes behind a cloud, over a second
        return float(np.interp(i, [n / 2, n / 2 + VALVE_FPS], [1.0, 0.6]))

    effects = Effects(blur_sigma_px=0.8, noise_sigma=4.0, lighting=lighting,
                      hide_head=hide_head, hide_tail=hide_tail)
    scene = BedScene(oblique_camera(width, height))
    truth = write_video(directory / "run.avi", scene, frames, VALVE_FPS, effects)
    write_setup(directory / "tracking.yaml")
    return VideoCase(directory / "run.avi", directory / "tracking.yaml", truth, VALVE_FPS,
                     VALVE_LEAD_S, frozenset(hide_head), frozenset(hide_tail), run.speed_m_s)


def charuco_views(directory: Path, camera: Camera, board: tuple[int, int], square_m: float,
                  marker_m: float, views: int = 10) -> list[Path]:
    """Images of a ChArUco board seen by `camera` (its K) from several tilted poses."""
    cv2 = _cv2()
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    charuco = cv2.aruco.CharucoBoard(board, square_m, marker_m, dictionary)
    px_per_square = 80
    flat = charuco.generateImage((board[0] * px_per_square, board[1] * px_per_square))
    m_per_px = square_m / px_per_square
    # board pixels -> board plane (m); the board's origin at its top-left corner, y down
    plane_from_px = np.array([[m_per_px, 0, 0], [0, m_per_px, 0], [0, 0, 1.0]])
    centre = np.array([board[0] * square_m / 2, board[1] * square_m / 2, 0.0])
    paths = []
    for k in range(views):
        tilt_x, tilt_y = 0.35 * math.cos(2 * math.pi * k / views), 0.35 * math.sin(
            2 * math.pi * k / views)
        R, _ = cv2.Rodrigues(np.array([tilt_x, tilt_y, 0.1 * k]))
        # the board's centre moves around the image too (it pins the principal point)
        shift = 0.06 * np.array([math.cos(2.4 * k), math.sin(2.4 * k), 0.0])
        t = np.array([0.0, 0.0, 0.5 + 0.02 * k]) + shift - R @ centre
        h = camera.K @ np.column_stack([R[:, 0], R[:, 1], t]) @ plane_from_px
        image = cv2.warpPerspective(flat, h, (camera.width, camera.height),
                                    flags=cv2.INTER_LINEAR, borderValue=255)
        path = directory / f"board_{k}.png"
        cv2.imwrite(str(path), image)
        paths.append(path)
    return paths


@dataclass(frozen=True)
class LoopClip:
    """A clip for the tracker node to loop: the robot moves along x at `speed_m_s` (with a surge
    and a sway at `period_s`) for `moving_s`, then stands with its head marker hidden (lost)
    until `clip_s`. Blur, noise, a lighting change and one hidden frame while it moves."""

    video: Path
    setup: Path
    speed_m_s: float
    x0: float
    moving_s: float
    clip_s: float
    period_s: float
    truth: Truth

    def clip_start(self, stamps: np.ndarray, x: np.ndarray) -> float:
        """When a play of the clip began (system clock), from moving poses (stamp, centre x);
        the surge makes each estimate off by up to its amplitude / speed, the median less."""
        return float(np.median(stamps - (x - self.x0) / self.speed_m_s))


def loop_clip(directory: Path, speed_m_s: float = 0.03, moving_s: float = 28.0,
              clip_s: float = 48.0, fps: float = 10.0, period_s: float = 2.0,
              surge_m: float = 0.004, sway_m: float = 0.006) -> LoopClip:
    directory.mkdir(parents=True, exist_ok=True)
    x0 = 0.14  # the tail marker at -0.06 m, the head's at 1.18 m at the end: both in view
    n_moving, n = round(moving_s * fps), round(clip_s * fps)
    run = straight_run(speed_m_s, moving_s, fps, x0=x0, y0=0.25, period_s=period_s,
                       surge_m=surge_m, sway_m=sway_m)
    still = np.repeat(run[-1:], n - n_moving, axis=0)

    def lighting(i: int) -> float:  # a cloud over a second, a third into the motion
        return float(np.interp(i, [n_moving / 3, n_moving / 3 + fps], [1.0, 0.6]))

    hidden = {round(n_moving * 0.6)} | set(range(n_moving, n))  # one frame, then lost
    effects = Effects(lighting=lighting, hide_head=hidden)
    scene = BedScene(oblique_camera())
    truth = write_video(directory / "loop.avi", scene, np.concatenate([run, still]), fps,
                        effects)
    write_setup(directory / "tracking.yaml")
    return LoopClip(directory / "loop.avi", directory / "tracking.yaml", speed_m_s, x0,
                    moving_s, clip_s, period_s, truth)
