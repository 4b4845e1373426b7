"""The path as numbers: `t_s,com_x_m,com_y_m`, seconds since the gait started and metres in odom."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from snake_control.bringup.report import Track

HEADER = "t_s,com_x_m,com_y_m"


def write_csv(path: Path, track: Track) -> None:
    np.savetxt(path, np.column_stack([track.t, track.com]), delimiter=",", header=HEADER,
               comments="")
