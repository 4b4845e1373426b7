"""A camera's calibration: the YAML layout ROS's camera_calibration_parsers read and write.

    image_width, image_height, camera_name,
    camera_matrix {rows: 3, cols: 3, data}, distortion_model: plumb_bob,
    distortion_coefficients {rows: 1, cols: 5, data}, rectification_matrix, projection_matrix

so a file from `ros2 run camera_calibration cameracalibrator` works here and a file from
`snake-track calibrate` works with ROS's camera drivers. Reading needs no OpenCV.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from snake_control.tracking.setup_file import SetupError

DISTORTION_MODELS = ("plumb_bob", "rational_polynomial")


@dataclass(frozen=True)
class CameraCalibration:
    """Intrinsics K (3, 3), distortion coefficients D and the image size they hold for."""

    width: int
    height: int
    K: np.ndarray
    D: np.ndarray
    name: str = "camera"
    distortion_model: str = "plumb_bob"


def _matrix(data: dict[str, Any], key: str, rows: int, cols: int | None,
            source: str) -> np.ndarray:
    m = data.get(key)
    ok = isinstance(m, dict) and isinstance(m.get("data"), list) and m.get("rows") == rows
    values = m.get("data") if ok and isinstance(m, dict) else None
    if ok and isinstance(m, dict) and values is not None:
        n = m.get("cols")
        ok = (isinstance(n, int) and (cols is None or n == cols) and len(values) == rows * n
              and all(isinstance(v, (int, float)) and math.isfinite(v) for v in values))
    if not ok or values is None:
        shape = f"{rows} x {cols}" if cols is not None else f"{rows} x N"
        raise SetupError(f"{source}: {key} = {m!r}: allowed is {{rows: {rows}, cols, data}} "
                         f"with {shape} finite numbers")
    return np.asarray(values, dtype=float).reshape(rows, -1)


def load_calibration(path: Path | str) -> CameraCalibration:
    """The calibration at `path`; SetupError (one line naming the key) for a bad file."""
    path = Path(path)
    source = f"camera = {str(path)!r}"
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise SetupError(f"{source}: cannot be read as YAML ({str(exc).splitlines()[0]})") \
            from None
    if not isinstance(data, dict):
        raise SetupError(f"{source}: allowed is camera_calibration_parsers' YAML mapping")
    for key in ("image_width", "image_height"):
        v = data.get(key)
        if not (isinstance(v, int) and not isinstance(v, bool) and 0 < v <= 100_000):
            raise SetupError(f"{source}: {key} = {v!r}: allowed is a whole number of pixels > 0")
    model = data.get("distortion_model", "plumb_bob")
    if model not in DISTORTION_MODELS:
        raise SetupError(f"{source}: distortion_model = {model!r}: allowed: "
                         f"{', '.join(DISTORTION_MODELS)}")
    K = _matrix(data, "camera_matrix", 3, 3, source)
    if not (K[0, 0] > 0 and K[1, 1] > 0 and K[2, 2] == 1.0):
        raise SetupError(f"{source}: camera_matrix = {K.ravel().tolist()}: allowed is "
                         "[fx, 0, cx, 0, fy, cy, 0, 0, 1] with fx, fy > 0")
    D = _matrix(data, "distortion_coefficients", 1, None, source).ravel()
    if len(D) not in (4, 5, 8, 12, 14):
        raise SetupError(f"{source}: distortion_coefficients has {len(D)} numbers: allowed "
                         "are 4, 5, 8, 12 or 14")
    return CameraCalibration(int(data["image_width"]), int(data["image_height"]), K, D,
                             str(data.get("camera_name", "camera")), str(model))


def _block(m: np.ndarray) -> dict[str, Any]:
    return {"rows": int(m.shape[0]), "cols": int(m.shape[1]),
            "data": [float(x) for x in m.ravel()]}


def write_calibration(cal: CameraCalibration, path: Path | str, header: str = "") -> None:
    """Write `cal` in camera_calibration_parsers' layout (a monocular camera)."""
    projection = np.hstack([cal.K, np.zeros((3, 1))])
    data = {"image_width": cal.width, "image_height": cal.height, "camera_name": cal.name,
            "camera_matrix": _block(cal.K), "distortion_model": cal.distortion_model,
            "distortion_coefficients": _block(cal.D.reshape(1, -1)),
            "rectification_matrix": _block(np.eye(3)),
            "projection_matrix": _block(projection)}
    text = yaml.safe_dump(data, sort_keys=False, default_flow_style=None)
    Path(path).write_text((header + "\n" if header else "") + text, encoding="utf-8")
