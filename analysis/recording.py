"""A recording's poses table as analysis input: a dense frame grid, fps and the walking direction.

Frames absent from the recording (e.g. a recovered, truncated file) become rows with status `missing`,
so every later step can treat the grid as uniform in time: time_s = frame / fps. Positions and angles
are taken at float32 precision, the precision every format keeps (the .mcap holds float64, the .rrd
and .poses.csv float32). The CSV keeps no metadata, so its fps is estimated from the time column
(snapped to the exact rate it was rounded from). Together this gives the same numbers from the .mcap,
.rrd and .poses.csv of one run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tracker import figure

# Frame rates whose decimal rounding (6 decimals in the CSV) must come back exactly.
COMMON_RATES = tuple(float(r) for r in (10, 12, 15, 24, 25, 30, 48, 50, 60, 90, 100, 120, 240)) + tuple(
    k * 1000 / 1001 for k in (24, 30, 60, 120))


@dataclass
class Recording:
    """The per-frame arrays an analysis needs, on a gap-free frame grid."""

    frame: np.ndarray  # (n,) int
    status: np.ndarray  # (n,) str: ok, low_confidence, lost, missing
    nodes: np.ndarray  # (n, 11, 2) input pixels, NaN where not tracked
    alpha: np.ndarray  # (n, 10) degrees
    clinical: dict[str, np.ndarray]  # figure.CLINICAL_NAMES → (n,)
    fps: float
    direction: int
    direction_source: str  # "metadata", "figure", "hip motion", "option" or "default"


def estimate_fps(frame: np.ndarray, time_s: np.ndarray) -> float:
    """Frames per second from the frame and time columns, snapped to a common rate when within rounding."""
    ok = np.isfinite(frame) & np.isfinite(time_s)
    f, t = frame[ok], time_s[ok]
    if len(f) < 2 or t[-1] <= t[0]:
        return float("nan")
    fps = float((f[-1] - f[0]) / (t[-1] - t[0]))
    tol = 2e-6 * fps * fps / max(f[-1] - f[0], 1)  # two units of the 6th decimal over the span, as a rate
    for rate in COMMON_RATES:
        if abs(fps - rate) <= max(tol, 1e-9 * rate):
            return rate
    return float(round(fps, 6))


def figure_direction(nodes: np.ndarray, alpha: np.ndarray) -> int | None:
    """The d whose figure.angles_from_nodes reproduces the recorded α (None when no frame has both)."""
    good = np.isfinite(nodes).all(axis=(1, 2)) & np.isfinite(alpha).all(axis=1)
    if not good.any():
        return None
    err = {d: float(np.mean(np.abs(figure.wrap_deg(figure.angles_from_nodes(nodes[good], d) - alpha[good]))))
           for d in (1, -1)}
    return 1 if err[1] <= err[-1] else -1


def hip_direction(nodes: np.ndarray) -> int | None:
    """Sign of the hip's net horizontal travel (None when it does not move)."""
    x = nodes[:, 6, 0]
    x = x[np.isfinite(x)]
    if len(x) < 2 or x[-1] == x[0]:
        return None
    return 1 if x[-1] > x[0] else -1


def column(table: dict[str, np.ndarray], name: str, keep: np.ndarray) -> np.ndarray:
    """A numeric column at float32 precision (as float64), rows `keep`."""
    return np.asarray(table[name], dtype=float)[keep].astype(np.float32).astype(float)


def from_table(table: dict[str, np.ndarray], meta: dict[str, Any], direction: int | None = None) -> Recording:
    """The analysis input from read_recording's (table, meta)."""
    raw_frame = np.asarray(table["frame"], dtype=float)
    keep = np.isfinite(raw_frame)
    raw_frame = raw_frame[keep].astype(int)
    fps = meta.get("fps")
    fps = float(fps) if isinstance(fps, int | float) and fps and fps > 0 else \
        estimate_fps(raw_frame.astype(float), np.asarray(table["time_s"], dtype=float)[keep])
    n = int(raw_frame.max() - raw_frame.min() + 1) if len(raw_frame) else 0
    frame = np.arange(n) + (int(raw_frame.min()) if n else 0)
    row = raw_frame - (frame[0] if n else 0)  # grid row of every recorded row (a repeated frame: last wins)
    status = np.full(n, "missing", dtype=object)
    status[row] = np.asarray(table["status"])[keep]
    nodes = np.full((n, figure.N_NODES, 2), np.nan)
    for i in range(figure.N_NODES):
        for c, axis in (("x", 0), ("y", 1)):
            nodes[row, i, axis] = column(table, f"{c}{i}", keep)
    alpha = np.full((n, figure.N_STICKS), np.nan)
    for j in range(figure.N_STICKS):
        alpha[row, j] = column(table, f"alpha{j}", keep)
    clinical = {}
    for name in figure.CLINICAL_NAMES:
        clinical[name] = np.full(n, np.nan)
        clinical[name][row] = column(table, name, keep)
    d, source = direction, "option"
    if d is None and meta.get("direction") in (1, -1):
        d, source = int(meta["direction"]), "metadata"
    if d is None:
        d, source = figure_direction(nodes, alpha), "figure"
    if d is None:
        d, source = hip_direction(nodes), "hip motion"
    if d is None:
        d, source = 1, "default"
    return Recording(frame, status.astype(str), nodes, alpha, clinical, fps, d, source)
