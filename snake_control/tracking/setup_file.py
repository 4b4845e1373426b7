"""The tracking setup (config/tracking.yaml): markers, their sizes and places, the camera file.

Written down once per bed and camera. Every key is checked before a frame is read: an unknown
key, a marker id outside the dictionary, an id used twice, fewer than four bed markers, a size
that is not a positive length. `SetupError` carries one line naming the key, the value and what
is allowed. No OpenCV import here: the dictionary's size comes from its name (DICT_4X4_50: 50).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

#: OpenCV's predefined ArUco dictionaries: DICT_<bits>X<bits>_<size> and the original one.
_DICTIONARY = re.compile(r"^DICT_(4X4|5X5|6X6|7X7)_(50|100|250|1000)$")
ORIGINAL_DICTIONARY = "DICT_ARUCO_ORIGINAL"
ORIGINAL_SIZE = 1024
MIN_BED_MARKERS = 4
#: Longest marker side and largest bed coordinate taken as plausible (m).
MAX_SIZE_M = 1.0
MAX_COORDINATE_M = 100.0
MAX_HEIGHT_M = 0.5
ROBOT_ROLES = ("head", "tail")


class SetupError(ValueError):
    """A tracking setup value that is not allowed; the message names the key, value and range."""


@dataclass(frozen=True)
class TrackingSetup:
    """What the camera sees: the dictionary, the robot's and the bed's markers, a calibration."""

    dictionary: str
    head_id: int
    tail_id: int
    robot_marker_size_m: float
    robot_marker_height_m: float
    bed_markers: dict[int, tuple[float, float]]
    bed_marker_size_m: float
    camera: Path | None
    source: str = ""

    @property
    def robot_ids(self) -> tuple[int, int]:
        return self.head_id, self.tail_id


KEYS = ("dictionary", "robot_markers", "robot_marker_size_m", "robot_marker_height_m",
        "bed_markers", "bed_marker_size_m", "camera")
DEFAULTS: dict[str, Any] = {"robot_marker_height_m": 0.0, "camera": ""}


def dictionary_size(name: object) -> int:
    """How many markers the named dictionary has; SetupError for a name OpenCV does not have."""
    if name == ORIGINAL_DICTIONARY:
        return ORIGINAL_SIZE
    match = _DICTIONARY.match(name) if isinstance(name, str) else None
    if match is None:
        raise SetupError(f"dictionary = {name!r}: allowed is an OpenCV ArUco dictionary name, "
                         f"DICT_{{4X4,5X5,6X6,7X7}}_{{50,100,250,1000}} or {ORIGINAL_DICTIONARY}")
    return int(match.group(2))


def _length(key: str, value: object, low: float, high: float, allow_zero: bool = False) -> float:
    ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
          and math.isfinite(value) and (low <= value if allow_zero else low < value)
          and value <= high)
    if not ok:
        bound = f"{low:g} to {high:g}" if allow_zero else f"> {low:g} and <= {high:g}"
        raise SetupError(f"{key} = {value!r}: allowed is a number of m, {bound}")
    return float(value)  # type: ignore[arg-type]


def _marker_id(key: str, value: object, size: int) -> int:
    if not (isinstance(value, int) and not isinstance(value, bool) and 0 <= value < size):
        raise SetupError(f"{key} = {value!r}: allowed is a whole number 0 to {size - 1} "
                         "(a marker id of the dictionary)")
    return value


def _bed_markers(value: object, size: int) -> dict[int, tuple[float, float]]:
    if not isinstance(value, dict) or len(value) < MIN_BED_MARKERS:
        raise SetupError(f"bed_markers = {value!r}: allowed is a mapping of at least "
                         f"{MIN_BED_MARKERS} marker ids to [x_m, y_m]")
    out: dict[int, tuple[float, float]] = {}
    for key, xy in value.items():
        marker = _marker_id("bed_markers id", key, size)
        ok = (isinstance(xy, (list, tuple)) and len(xy) == 2
              and all(isinstance(c, (int, float)) and not isinstance(c, bool)
                      and math.isfinite(c) and abs(c) <= MAX_COORDINATE_M for c in xy))
        if not ok:
            raise SetupError(f"bed_markers.{key} = {xy!r}: allowed is [x_m, y_m], each a number "
                             f"of m within ±{MAX_COORDINATE_M:g}")
        out[marker] = (float(xy[0]), float(xy[1]))
    points = list(out.values())
    if len(set(points)) < len(points):
        raise SetupError(f"bed_markers = {value!r}: allowed are distinct places, one a marker")
    # four points on one line give no homography
    centred = [(x - points[0][0], y - points[0][1]) for x, y in points]
    if max(abs(a[0] * b[1] - a[1] * b[0]) for a in centred for b in centred) < 1e-9:
        raise SetupError(f"bed_markers = {value!r}: allowed are places not all on one line")
    return out


def parse_setup(data: object, source: str = "", base: Path | None = None) -> TrackingSetup:
    """A TrackingSetup from the YAML's mapping; `base` resolves a relative `camera` path."""
    if not isinstance(data, dict):
        raise SetupError(f"{source or 'setup'}: allowed is a mapping of "
                         f"{', '.join(KEYS)}; got {type(data).__name__}")
    unknown = sorted(str(k) for k in data if k not in KEYS)
    if unknown:
        raise SetupError(f"{unknown[0]} = {data[unknown[0]]!r}: unknown key; allowed: "
                         f"{', '.join(KEYS)}")
    missing = [k for k in KEYS if k not in data and k not in DEFAULTS]
    if missing:
        raise SetupError(f"{missing[0]} is missing: every key but "
                         f"{', '.join(DEFAULTS)} is required")
    d = {**DEFAULTS, **data}
    size = dictionary_size(d["dictionary"])
    robot = d["robot_markers"]
    if not isinstance(robot, dict) or sorted(robot) != sorted(ROBOT_ROLES):
        raise SetupError(f"robot_markers = {robot!r}: allowed is {{head: ID, tail: ID}}")
    head = _marker_id("robot_markers.head", robot["head"], size)
    tail = _marker_id("robot_markers.tail", robot["tail"], size)
    if head == tail:
        raise SetupError(f"robot_markers = {robot!r}: allowed are two different ids")
    bed = _bed_markers(d["bed_markers"], size)
    shared = sorted({head, tail} & set(bed))
    if shared:
        role = "head" if shared[0] == head else "tail"
        raise SetupError(f"robot_markers.{role} = {shared[0]}: allowed is an id that is not "
                         "one of bed_markers")
    camera = d["camera"]
    if camera is None:
        camera = ""
    if not isinstance(camera, str):
        raise SetupError(f"camera = {camera!r}: allowed is a calibration file path, or empty")
    camera_path = None
    if camera:
        camera_path = Path(camera)
        if not camera_path.is_absolute() and base is not None:
            camera_path = base / camera_path
        if not camera_path.is_file():
            raise SetupError(f"camera = {camera!r}: no such file; allowed is a calibration "
                             "file (snake-track calibrate) or empty")
    return TrackingSetup(
        dictionary=str(d["dictionary"]), head_id=head, tail_id=tail,
        robot_marker_size_m=_length("robot_marker_size_m", d["robot_marker_size_m"], 0.0,
                                    MAX_SIZE_M),
        robot_marker_height_m=_length("robot_marker_height_m", d["robot_marker_height_m"], 0.0,
                                      MAX_HEIGHT_M, allow_zero=True),
        bed_markers=bed,
        bed_marker_size_m=_length("bed_marker_size_m", d["bed_marker_size_m"], 0.0, MAX_SIZE_M),
        camera=camera_path, source=source)


def load_setup(path: Path | str) -> TrackingSetup:
    """The setup file at `path`; SetupError (one line) for a missing, unreadable or bad file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SetupError(f"setup = {str(path)!r}: cannot be read ({exc.strerror or exc}); "
                         "allowed is a tracking YAML file") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else "not YAML"
        raise SetupError(f"setup = {str(path)!r}: not YAML ({first})") from None
    return parse_setup(data, str(path), path.parent)
