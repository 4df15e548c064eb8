"""The walking direction from the person's motion: walking across the view, the head travels the way the
person walks (d = +1 rightward, image x increasing).

The stick figure's knees tell the direction only through fits: on a poor silhouette (legs lost against
the ground, a dog at the feet) the wrong direction can fit a stretch better. The head's travel over the
first frames cannot be fooled that way; on a treadmill, or with a camera that follows the person, it is
too small to tell and the fits decide (tracking.Tracker's direction trial).
"""

from __future__ import annotations

import numpy as np

# Travel (× the person's height) below which the head's motion tells nothing: walking at 0.5 m/s a person
# of 1.75 m travels 0.29 heights a second; a head matched to ±1–2 px on a 70 px person jitters 0.03.
MIN_TRAVEL = 0.15


def direction_from_motion(heads: np.ndarray, height: float) -> int | None:
    """+1 or −1 from the head positions (n, 2) of consecutive frames (NaN where not fitted): the sign of
    the least-squares slope of x over the frames, when the travel it gives over them is at least
    MIN_TRAVEL × height; None otherwise."""
    heads = np.asarray(heads, dtype=float)
    t = np.flatnonzero(np.isfinite(heads).all(axis=1))
    if len(t) < 3 or not height > 0:
        return None
    x = heads[t, 0]
    slope = np.polyfit(t.astype(float), x, 1)[0]
    travel = slope * (t[-1] - t[0])
    if abs(travel) < MIN_TRAVEL * height:
        return None
    return 1 if travel > 0 else -1
