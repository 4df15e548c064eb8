"""The working resolution: frames whose person is much taller than the tracker needs are shrunk first.

Every scale-dependent setting of the tracker follows the person's measured height, so the tracker
works the same on a 150-px and on a 900-px person, but its cost grows with the pixels: the DP's
search areas and stick samples with the height, the front end with the frame area. The person's
height is measured on a few frames spread over the input (the tallest silhouette, on frames shrunk
to about COARSE_ROWS rows for speed) and the frames are shrunk so that the person is about
TARGET_HEIGHT px tall; results are mapped back to input pixels by the source's `scale`.
"""

from __future__ import annotations

import cv2
import numpy as np

from .silhouette import SilhouetteParams, segment
from .sources import FrameSource

TARGET_HEIGHT = 200.0  # px: the person's working height (150–250 px keeps every joint several px apart)
COARSE_ROWS = 240  # frames are measured at about this many rows
SAMPLES = 8


def person_height(source: FrameSource, background: np.ndarray, samples: int = SAMPLES) -> float | None:
    """The tallest silhouette (px of the field-extracted frames) among `samples` frames spread over
    the source, or None when none shows anyone. `background` is at the field-extracted size."""
    h = background.shape[0]
    coarse = max(1.0, h / COARSE_ROWS)
    size = (max(1, round(background.shape[1] / coarse)), max(1, round(h / coarse)))
    small_bg = cv2.resize(background, size, interpolation=cv2.INTER_AREA)
    count = source.frame_count or samples
    wanted = set(np.linspace(0, max(count - 1, 0), samples).round().astype(int).tolist())
    params = SilhouetteParams()
    best = 0
    saved, source.working_scale = source.working_scale, 1.0
    try:
        for i, frame in source:
            if i in wanted:
                small = cv2.resize(frame, size, interpolation=cv2.INTER_AREA)
                rows = np.flatnonzero(segment(small, small_bg, params)[1].any(axis=1))
                if rows.size:
                    best = max(best, int(rows[-1] - rows[0] + 1))
            if i >= max(wanted):
                break
    finally:
        source.working_scale = saved
    return best * coarse if best else None


def working_scale(height: float | None, target: float = TARGET_HEIGHT) -> float:
    """The shrink factor (≥ 1) that brings a person of this height (px) to about `target` px."""
    if height is None or not height > target:
        return 1.0
    return float(height / target)


def apply_working_scale(source: FrameSource, background: np.ndarray) -> np.ndarray:
    """Set the source's working scale from the measured person and return the background at it."""
    source.working_scale = working_scale(person_height(source, background))
    return source.shrink(background)
