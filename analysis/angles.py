"""The joint angles an analysis reports, as tracker/figure.py defines them (flexion positive, measured
toward the walking direction, so the same for both directions):

* hip_flex_a/b, knee_flex_a/b, trunk_tilt: the recorded clinical columns (figure.clinical_angles);
* shoulder_flex_a/b = α1/α2 and elbow_flex_a/b = α3/α4 (figure.py's clinical angles of the arms),
  reported when the arm was tracked: finite on at least half of the ok frames.

Leg a is nodes 7/9 and arm a nodes 2/4 throughout a run.
"""

from __future__ import annotations

import numpy as np

from tracker.figure import CLINICAL_NAMES

from .recording import Recording

ARM_ALPHA = {"shoulder_flex_a": 1, "shoulder_flex_b": 2, "elbow_flex_a": 3, "elbow_flex_b": 4}


def raw_angles(rec: Recording) -> dict[str, np.ndarray]:
    """Per-frame angles as recorded (NaN where not tracked)."""
    out = {name: rec.clinical[name].copy() for name in CLINICAL_NAMES}
    ok = rec.status == "ok"
    for name, j in ARM_ALPHA.items():
        values = rec.alpha[:, j]
        if ok.any() and np.isfinite(values[ok]).mean() >= 0.5:
            out[name] = values.copy()
    return out


def leg_angle_names(names: list[str], leg: str) -> list[str]:
    """The angles that belong with one leg's cycles: its own side's and the trunk."""
    return [n for n in names if n.endswith(f"_{leg}") or n == "trunk_tilt"]
