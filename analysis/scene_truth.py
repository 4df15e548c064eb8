"""A rendered scene's exact truth as a poses table, and its true gait parameters, to validate the
analysis without tracking error (tracker/scene.py defines the scene and its physical events)."""

from __future__ import annotations

import numpy as np

from tracker.figure import POSE_COLUMNS
from tracker.scene import Scene, walking_speed


def truth_table(scene: Scene) -> dict[str, np.ndarray]:
    """figure.POSE_COLUMNS from the scene's truth: every frame `ok`, energy 0."""
    n = len(scene.truth["frame"])
    table = {c: np.asarray(scene.truth[c], dtype=float) for c in POSE_COLUMNS if c in scene.truth}
    table["status"] = np.array(["ok"] * n)
    table["energy"] = np.zeros(n)
    return {c: table[c] for c in POSE_COLUMNS}


def true_parameters(scene: Scene) -> dict[str, float]:
    """Cadence (steps/min), stance % (mean over the physical events' complete cycles) and stride
    length (px: mean speed × stride time, the same overground and on the treadmill's belt)."""
    p = scene.params
    stance = []
    for leg in "ab":
        ev = sorted((e for e in scene.events if e[0] == leg), key=lambda e: e[3])
        strikes = [e[3] for e in ev if e[1] == "heel_strike"]
        for t0, t1 in zip(strikes[:-1], strikes[1:], strict=True):
            offs = [e[3] for e in ev if e[1] == "toe_off" and t0 < e[3] < t1]
            if offs:
                stance.append(100 * (offs[0] - t0) / (t1 - t0))
    return {"cadence": p.cadence, "stance_pct": float(np.mean(stance)) if stance else float("nan"),
            "stride_length_px": walking_speed(p) * p.stride_s, "stride_time": p.stride_s}
