"""Automatic start: the first stick figure of a run, fitted without prediction (the paper placed it by hand).

The person's height is measured from the silhouette, the head is put at the top of the silhouette where
the distance to the contour peaks, and every other node gets a wide search area where a walking body can
have it (from body proportions and the silhouette's extent at that height). A coarse DP over those areas
is refined by a fine one around its answer; when its two legs lie on one limb while the silhouette
shows a second one (a thigh cut by a hole, a shoe lost against the ground), one leg is re-fitted onto
it (`leg_separation`). Leg a starts as the one with the leading knee, arm a as the forward arm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import body
from .dp import Constraints, DPResult, SearchArea, solve
from .leg_separation import explain_both_legs


@dataclass(frozen=True)
class Extent:
    """Where the silhouette is: its rows, its height, and per-row horizontal extent."""

    top: int
    bottom: int
    left: np.ndarray  # (H_img,) leftmost column per row (−1 where the row is empty)
    right: np.ndarray

    @property
    def height(self) -> int:
        return self.bottom - self.top + 1

    def columns(self, y0: float, y1: float) -> tuple[float, float]:
        """Leftmost and rightmost silhouette column between rows y0 and y1."""
        rows = np.arange(max(self.top, int(np.floor(y0))), min(self.bottom, int(np.ceil(y1))) + 1)
        rows = rows[self.left[rows] >= 0] if rows.size else rows
        if rows.size == 0:
            return float(self.left[self.left >= 0].min()), float(self.right.max())
        return float(self.left[rows].min()), float(self.right[rows].max())


def extent(silhouette: np.ndarray) -> Extent | None:
    """The silhouette's extent, or None when it is empty."""
    rows = np.flatnonzero(silhouette.any(axis=1))
    if rows.size == 0:
        return None
    any_col = silhouette.any(axis=1)
    left = np.where(any_col, silhouette.argmax(axis=1), -1)
    right = np.where(any_col, silhouette.shape[1] - 1 - silhouette[:, ::-1].argmax(axis=1), -1)
    return Extent(int(rows[0]), int(rows[-1]), left, right)


def head_estimate(silhouette: np.ndarray, distance: np.ndarray, ext: Extent, height: float) -> np.ndarray:
    """Head centre: in the top band of the silhouette, the point farthest from the contour; but where that
    lies deeper than 1.5 head radii below the top (a head eroded before a background of its colour is
    narrower than the shoulders, whose top that point then is), a head radius below the top, at the
    column of that row farthest from the contour."""
    r = body.HEAD_RADIUS * height
    y1 = min(ext.bottom, int(round(ext.top + 2.2 * r)))
    band = np.where(silhouette[ext.top:y1 + 1], distance[ext.top:y1 + 1], 0)
    iy, ix = np.unravel_index(int(np.argmax(band)), band.shape)
    if iy <= 1.5 * r:
        return np.array([float(ix), float(ext.top + iy)])
    y = min(ext.bottom, int(round(ext.top + r)))
    row = np.where(silhouette[y], distance[y], 0)
    return np.array([float(np.argmax(row)), float(y)])


def _box(x0: float, x1: float, y0: float, y1: float, step: float) -> SearchArea:
    """Grid of step `step` covering the box [x0, x1] × [y0, y1] (at least one point)."""
    cols = max(1, int(np.floor((x1 - x0) / step)) + 1)
    rows = max(1, int(np.floor((y1 - y0) / step)) + 1)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    ox = round(cx - (cols - 1) * step / 2)
    oy = round(cy - (rows - 1) * step / 2)
    return SearchArea((float(ox), float(oy)), float(step), (rows, cols))


def start_areas(head: np.ndarray, ext: Extent, lengths: np.ndarray, d: int, step: float) -> list[SearchArea]:
    """Wide search areas of every node for a walking person whose head is at `head`."""
    h = ext.height
    y_neck = head[1] + lengths[0]
    y_hip = y_neck + lengths[5]
    y_knee = y_hip + lengths[6]
    y_ankle = ext.bottom - body.ANKLE_HEIGHT * h
    x_body = head[0]
    margin = 0.04 * h

    def limb(y: float, dy: float, lead: bool | None, spread: float) -> SearchArea:
        lo, hi = ext.columns(y - dy, y + dy)
        lo, hi = min(lo, x_body - spread) - margin, max(hi, x_body + spread) + margin
        mid = (lo + hi) / 2
        if lead is not None:  # leading limb: the front part of the extent; trailing: the back part
            front = (lead and d > 0) or (not lead and d < 0)
            third = (hi - lo) / 6
            lo, hi = (mid - third, hi) if front else (lo, mid + third)
        return _box(lo, hi, y - dy, y + dy, step)

    neck = _box(head[0] - 0.08 * h, head[0] + 0.08 * h, y_neck - 0.04 * h, y_neck + 0.04 * h, step)
    hip = _box(head[0] - 0.12 * h, head[0] + 0.12 * h, y_hip - 0.05 * h, y_hip + 0.05 * h, step)
    elbow_y = y_neck + 0.8 * lengths[1]
    wrist_y = y_neck + 0.8 * (lengths[1] + lengths[3])
    areas = [
        SearchArea((round(head[0]), round(head[1])), 1.0, (1, 1)),
        neck,
        limb(elbow_y, 0.1 * h, True, 0.12 * h), limb(elbow_y, 0.1 * h, False, 0.12 * h),
        limb(wrist_y, 0.12 * h, True, 0.2 * h), limb(wrist_y, 0.12 * h, False, 0.2 * h),
        hip,
        limb(y_knee, 0.07 * h, True, 0.1 * h), limb(y_knee, 0.07 * h, False, 0.1 * h),
        # A swing foot is lifted by up to ~0.15 h and may trail behind its knee: no split for ankles.
        limb(y_ankle - 0.08 * h, 0.11 * h, None, 0.1 * h), limb(y_ankle - 0.08 * h, 0.11 * h, None, 0.1 * h),
    ]
    return areas


def union_area(a: SearchArea, b: SearchArea) -> SearchArea:
    """The grid of step a.step covering both areas' boxes."""
    x0, y0 = min(a.xs()[0], b.xs()[0]), min(a.ys()[0], b.ys()[0])
    x1, y1 = max(a.xs()[-1], b.xs()[-1]), max(a.ys()[-1], b.ys()[-1])
    return _box(x0, x1, y0, y1, a.step)


def refine_areas(nodes: np.ndarray, radius: int) -> list[SearchArea]:
    """Step-1 areas of the given radius around each node."""
    return [SearchArea.around(n, radius, 1.0) for n in nodes]


def fit_start(potential: np.ndarray, silhouette: np.ndarray, distance: np.ndarray, d: int,
              lengths: np.ndarray | None = None, tolerance: float = 0.25,
              spacing: float = 1.5,
              low_energy: float | None = None) -> tuple[DPResult, float, list[SearchArea]]:
    """(fit, measured height, coarse areas) of the first figure with walking direction d. low_energy:
    the mean potential of a confident leg fit, the bar a re-fitted second leg must clear (None: the
    legs are not checked, e.g. for the squared potential, which has no such scale)."""
    ext = extent(silhouette)
    if ext is None:
        raise ValueError("no silhouette to start from")
    height = float(ext.height)
    if lengths is None:
        lengths = body.stick_lengths_for_height(height)
    head = head_estimate(silhouette, distance, ext, height)
    step = max(1.0, round(0.025 * height))
    cons = Constraints(np.stack([lengths * (1 - tolerance), lengths * (1 + tolerance)], axis=1),
                       body.ANGLE_RANGES, d, spacing, nominal=lengths)
    areas = start_areas(head, ext, lengths, d, step)
    coarse = solve(potential, areas, cons)
    if not np.isfinite(coarse.energy):
        return coarse, height, areas
    fine_areas = refine_areas(coarse.nodes, int(step))
    fine_areas[0] = SearchArea.around(head, max(1, int(step)), 1.0)
    fine = solve(potential, fine_areas, cons)
    fit = fine if fine.energy <= coarse.energy else coarse
    if low_energy is not None:
        fit = explain_both_legs(potential, fit, union_area(areas[7], areas[8]), areas[9], cons, distance,
                                low_energy, int(step))
    return fit, height, areas
