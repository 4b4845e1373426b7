"""Checks that a written figure is a picture with something drawn on it, not just a PNG header."""

from pathlib import Path

import numpy as np
from matplotlib import image


def assert_drawn_figure(path: Path, min_width: int = 300, min_height: int = 200,
                        min_colours: int = 4, min_ink: float = 0.005) -> None:
    """The PNG decodes, is at least this large, and carries drawing: several colours, and at
    least `min_ink` of its pixels differ from the most common (background) colour."""
    pixels = image.imread(str(path))
    height, width = pixels.shape[:2]
    assert pixels.ndim == 3 and width >= min_width and height >= min_height, \
        f"{path}: {width}x{height} px, expected at least {min_width}x{min_height}"
    rgb = np.round(pixels[..., :3] * 255).astype(np.uint8).reshape(-1, 3)
    colours, counts = np.unique(rgb, axis=0, return_counts=True)
    assert len(colours) >= min_colours, f"{path}: only {len(colours)} colours: a blank figure?"
    ink = 1.0 - counts.max() / counts.sum()
    assert ink >= min_ink, f"{path}: {ink:.2%} of the pixels drawn: a blank figure?"
