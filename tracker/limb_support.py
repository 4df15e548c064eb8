"""Limb-width support: a shank lies on something about as thick as a shank, not on a wide blob.

Eq. 3.4's σ = d/3 makes a thick blob (a dog inside the silhouette at the feet) attractive over a wide
area. The shanks get a field of their own: the potential plus a cost where the silhouette's distance to
the contour exceeds the width of two overlapping shanks (2 × LIMB_HALF_WIDTH × height), rising to 1
(the cost of background) at twice that.
"""

from __future__ import annotations

import numpy as np

LIMB_HALF_WIDTH = 0.03  # a shank's half-width / height (the renderer's: 0.03 at the knee, 0.02 at the ankle)
SHANK_NODES = (9, 10)


def shank_field(potential: np.ndarray, distance: np.ndarray, height: float) -> np.ndarray:
    """The potential raised where the silhouette is thicker than two shanks side by side (float32)."""
    wide = 2.0 * LIMB_HALF_WIDTH * height
    excess = np.clip((np.asarray(distance, np.float32) - wide) / max(wide, 1e-6), 0.0, 1.0)
    return np.minimum(1.0, potential + excess).astype(np.float32)


def shank_potentials(potential: np.ndarray, distance: np.ndarray, height: float) -> dict[int, np.ndarray]:
    """stick_potentials for dp.solve: the shank field for both shanks (the sticks ending at the ankles)."""
    field = shank_field(potential, distance, height)
    return {k: field for k in SHANK_NODES}
