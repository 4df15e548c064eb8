"""Gait Variable Scores and the Gait Profile Score (Baker et al. 2009, Gait & Posture 30:265–269).

GVS of an angle = RMS over the 101 points of (our cycle mean − the normal mean), in degrees.
GPS = RMS of the GVS of the sagittal angles Baker's GPS also holds that we measure: hip and knee
flexion of both legs (trunk tilt is scored, but not part of the GPS; see analysis/normal.py).
"""

from __future__ import annotations

import numpy as np

from .cycles import LegCycles

GPS_ANGLES = ("hip_flex", "knee_flex")


def gvs(mean: np.ndarray, normal_mean: np.ndarray) -> float:
    """RMS difference (degrees) of two curves over the cycle."""
    return float(np.sqrt(np.mean((np.asarray(mean) - np.asarray(normal_mean)) ** 2)))


def scores(legs: dict[str, LegCycles], normal: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, float]:
    """"GVS <angle>_<leg>" per leg angle with a normal curve, "GVS trunk_tilt" (both legs' cycles
    pooled) and "GPS"; nothing for legs without cycles."""
    out: dict[str, float] = {}
    for leg, lc in legs.items():
        for name in GPS_ANGLES:
            key = f"{name}_{leg}"
            if key in lc.mean and name in normal:
                out[f"GVS {key}"] = gvs(lc.mean[key], normal[name][0])
    trunk = [lc.curves["trunk_tilt"] for lc in legs.values() if "trunk_tilt" in lc.curves]
    if trunk and "trunk_tilt" in normal:
        out["GVS trunk_tilt"] = gvs(np.concatenate(trunk).mean(axis=0), normal["trunk_tilt"][0])
    parts = [v for k, v in out.items() if k.split(" ")[1].rsplit("_", 1)[0] in GPS_ANGLES]
    if parts:
        out["GPS"] = float(np.sqrt(np.mean(np.square(parts))))
    return out
