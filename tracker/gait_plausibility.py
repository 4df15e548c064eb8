"""Gait plausibility: a walking foot never rises far above the ground, so an ankle high up costs extra.

In walking the ankle joint centre rises at most ANKLE_RISE of the leg length (hip to ankle) above its
height in stance (gait_mocap, both legs: 0.177 and 0.183). A shank lying backwards on something at the
feet (a dog inside the silhouette) puts its ankle at knee height, three times that: the per-node cost
below lets the DP refuse such a figure while it stays exact (a unary cost on each ankle candidate).
"""

from __future__ import annotations

import numpy as np

from . import body
from .dp import SearchArea

ANKLE_RISE = 0.18  # max ankle rise in walking / leg length (gait_mocap gait-pig: L 0.183, R 0.177)
ANKLE_NODES = (9, 10)


def ground_row(silhouette: np.ndarray, feet_x: np.ndarray, reach: float) -> float | None:
    """The lowest silhouette row (y of its pixel centres' bottom edge) in the columns within reach of the
    feet's x: one foot is on the ground in walking. None without silhouette there."""
    h, w = silhouette.shape
    lo = int(max(0, np.floor(np.min(feet_x) - reach)))
    hi = int(min(w, np.ceil(np.max(feet_x) + reach) + 1))
    if lo >= hi:
        return None
    rows = np.nonzero(silhouette[:, lo:hi].any(axis=1))[0]
    return None if rows.size == 0 else float(rows[-1])


def ankle_rise_costs(areas: list[SearchArea], ground: float | None, lengths: np.ndarray,
                     height: float) -> list:
    """Per-node costs (None but at the ankles): an ankle candidate higher than a walking ankle gets
    shank length × (excess / allowed rise)², the cost of a shank wholly off the silhouette per allowed
    rise of excess; 0 where walking puts ankles."""
    costs: list = [None] * len(areas)
    if ground is None or not np.isfinite(height):
        return costs
    rise = ANKLE_RISE * float(lengths[6] + lengths[8])  # thigh + shank of leg a (the legs are equal)
    top = ground - body.ANKLE_HEIGHT * height - rise  # the highest a walking ankle goes (image y)
    for k in ANKLE_NODES:
        excess = np.maximum(0.0, top - areas[k].ys())[:, None] / max(rise, 1e-9)
        shank = float(lengths[k - 1])
        costs[k] = np.broadcast_to(shank * excess * excess, areas[k].shape)
    return costs


def add_costs(unary: list, extra: list) -> list:
    """Per-node sums of two cost lists (None is no cost)."""
    return [a if b is None else (b if a is None else a + b) for a, b in zip(unary, extra, strict=True)]


def with_ankle_rise(unary: list, areas: list[SearchArea], silhouette: np.ndarray, predicted: np.ndarray,
                    lengths: np.ndarray, height: float) -> list:
    """unary plus the ankle-rise costs, the ground taken under the predicted ankles (within a shank)."""
    ground = ground_row(silhouette, predicted[list(ANKLE_NODES), 0], float(lengths[8]))
    return add_costs(unary, ankle_rise_costs(areas, ground, lengths, height))


# Shank orientation θ (from the downward vertical, + toward the walking direction) in walking:
# gait_mocap gait-pig L −51.0° … 20.6°, R −50.2° … 22.3°.
SHANK_RANGE = (-51.0, 22.0)


class ShankCost:
    """One shank's orientation cost (a dp.solve stick cost): 0 within SHANK_RANGE, shank length ×
    (excess / (90° − limit))² beyond it, so a flat shank costs what a shank off the silhouette does."""

    def __init__(self, shank: float) -> None:
        self.shank = shank

    def _outside(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """(flat indices of the orientations outside the range, their costs), None when there are none:
        the rest cost 0."""
        lo, hi = SHANK_RANGE
        flat = np.ravel(np.asarray(theta, dtype=np.float64))
        if flat.size == 0 or (lo <= flat.min() and flat.max() <= hi):  # (a table often lies all inside)
            return None
        index = np.flatnonzero((flat < lo) | (flat > hi))
        t = flat[index]
        excess = np.maximum(lo - t, 0.0) / (90.0 + lo) + np.maximum(t - hi, 0.0) / (90.0 - hi)
        return index, self.shank * excess * excess

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        out = np.zeros(np.shape(theta))
        self.add_to(out, theta)
        return out

    def add_to(self, table: np.ndarray, theta: np.ndarray) -> None:
        """table += self(theta) in place (table contiguous, theta's shape), the same sums, on the entries
        whose cost is not 0 only (most of a table lies within walking's range; adding 0 changes nothing)."""
        found = self._outside(theta)
        if found is not None:
            if not table.flags.c_contiguous:
                raise ValueError("add_to needs a contiguous table")
            table.reshape(-1)[found[0]] += found[1]  # (a view of it)


def shank_orientation_costs(lengths: np.ndarray) -> dict:
    """dp.solve stick_costs for both shanks (ShankCost)."""
    return {k: ShankCost(float(lengths[k - 1])) for k in ANKLE_NODES}
