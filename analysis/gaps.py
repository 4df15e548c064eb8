"""Gaps: frames without a good fit. Short ones are bridged by linear interpolation, long ones split
the data into segments that are filtered and searched for events on their own."""

from __future__ import annotations

import numpy as np


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index ranges where a boolean mask is True."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(m[1:] != m[:-1])
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def bridgeable(good: np.ndarray, max_gap: int) -> np.ndarray:
    """Per frame: inside an interior stretch of at most max_gap bad frames (between two good ones)."""
    out = np.zeros(len(good), dtype=bool)
    for a, b in runs(~good):
        if a > 0 and b < len(good) and b - a <= max_gap:
            out[a:b] = True
    return out


def fill(values: np.ndarray, good: np.ndarray, max_gap: int) -> np.ndarray:
    """values (n, …) with bad frames in short interior gaps linearly interpolated from their good
    neighbours, and NaN in every other bad frame."""
    values = np.asarray(values, dtype=float)
    out = np.where(good.reshape((-1,) + (1,) * (values.ndim - 1)), values, np.nan)
    bridge = bridgeable(good, max_gap)
    if bridge.any() and good.any():
        idx = np.arange(len(good))
        flat = out.reshape(len(good), -1)
        for k in range(flat.shape[1]):
            col_good = good & np.isfinite(flat[:, k])
            if col_good.sum() >= 2:
                flat[bridge, k] = np.interp(idx[bridge], idx[col_good], flat[col_good, k])
        out = flat.reshape(values.shape)
    return out


def max_gap_frames(max_gap_s: float, fps: float) -> int:
    """The longest bridged gap in frames (rounded down; a hair of tolerance for binary fractions)."""
    return int(np.floor(max_gap_s * fps + 1e-9)) if np.isfinite(fps) else 0
