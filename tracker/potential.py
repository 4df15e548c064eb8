"""The paper's potential fields (Eqs. 3.3 and 3.4): what the stick figure's energy is summed over."""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np


def sigma_field(skel: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """σ_k = d(k)/3 at skeleton points, 0 elsewhere (paper: a third of the distance to the contour)."""
    skel = np.asarray(skel, bool)
    out = np.zeros(skel.shape, np.float32)
    at = np.flatnonzero(skel)  # only the skeleton's few points are divided
    out.ravel()[at] = np.asarray(dist, np.float32).ravel()[at] / np.float32(3.0)
    return out


# Points whose prefix lengths are within this factor share one stamping block (fewer, larger blocks).
_GROUP_GROWTH = 1.25


@functools.lru_cache(maxsize=8)
def _offsets(radius: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integer offsets (dy, dx) with |dy|, |dx| ≤ radius sorted by |o|², and those |o|² (int64).

    Every offset with |o|² ≤ R² for R < radius + 1 is in it, so any |o| ≤ R is a prefix of the table.
    """
    r = np.arange(-radius, radius + 1)
    dy, dx = (a.ravel() for a in np.meshgrid(r, r, indexing="ij"))
    r2 = dy * dy + dx * dx
    order = np.argsort(r2, kind="stable")
    return dy[order], dx[order], r2[order]


def potential_gaussian(skel: np.ndarray, sigma: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """Eq. 3.4: P(x) = min_k 1 − exp(−|x − k|² / (2σ_k²)) over skeleton points k, for every pixel x.

    Point k is only stamped within R_k = σ_k·sqrt(2·ln(1/tol)), where its term is < 1 − tol; elsewhere
    P = 1, so |P − exact| ≤ tol everywhere (plus float32 rounding). Values in [0, 1], 0 at skeleton
    points, all ones without skeleton. Skeleton points with σ_k ≤ 0 only give P = 0 at themselves.
    """
    skel = np.asarray(skel, bool)
    h, w = skel.shape
    ky, kx = np.divmod(np.flatnonzero(skel), w)  # np.nonzero's points, in its order, ~10× faster
    if ky.size == 0:
        return np.ones((h, w), np.float32)
    sig = np.asarray(sigma)[ky, kx].astype(np.float64)
    sig = np.where(sig > 0, sig, 1e-12)
    t_cut = math.log(1.0 / tol)  # 1 − exp(−t) < 1 − tol  ⇔  t < ln(1/tol)
    rad2 = 2.0 * t_cut * sig * sig  # R_k²: squared radius of influence
    pad = int(math.floor(math.sqrt(rad2.max())))
    dy, dx, r2 = _offsets(pad)
    # n_k: length of the prefix of offsets with |o|² ≤ R_k²  (strict t < t_cut differs only by ≤ tol).
    n = np.searchsorted(r2, rad2, side="right")
    # The stamps land in the skeleton's bounding box grown by R_max: a canvas of that size (row-major)
    ymin, xmin = int(ky.min()), int(kx.min())
    hp, wp = int(ky.max()) - ymin + 1 + 2 * pad, int(kx.max()) - xmin + 1 + 2 * pad
    flat_off = (dy * wp + dx).astype(np.int32)
    base = ((ky - ymin + pad) * wp + (kx - xmin + pad)).astype(np.int32)
    inv = (1.0 / (2.0 * sig * sig)).astype(np.float32)
    r2f = r2.astype(np.float32)
    t = np.full(hp * wp, np.inf, np.float32)
    # Points are stamped in a few dense (points × offsets) blocks with a common prefix length m ≥ n_k;
    # offsets beyond R_k only add exact terms ≥ ln(1/tol), so a longer prefix never hurts accuracy.
    order = np.argsort(n, kind="stable")
    n_sorted = n[order]
    start = 0
    while start < n_sorted.size:
        stop = int(np.searchsorted(n_sorted, _GROUP_GROWTH * n_sorted[start], side="right"))
        pts = order[start:stop]
        m = n_sorted[stop - 1]
        idx = base[pts, None] + flat_off[None, :m]
        val = inv[pts, None] * r2f[None, :m]
        np.minimum.at(t, idx.ravel(), val.ravel())
        start = stop
    # Only the canvas was stamped (its part inside the image is kept); everything else stays P = 1.
    out = np.ones((h, w), np.float32)
    y0, y1 = max(ymin - pad, 0), min(ymin - pad + hp, h)
    x0, x1 = max(xmin - pad, 0), min(xmin - pad + wp, w)
    t = t.reshape(hp, wp)[y0 - ymin + pad : y1 - ymin + pad, x0 - xmin + pad : x1 - xmin + pad]
    out[y0:y1, x0:x1] = 1.0 - np.exp(-t)
    return out


def potential_squared(skel: np.ndarray) -> np.ndarray:
    """Eq. 3.3: P(x) = min_k |x − k|², the squared Euclidean distance to the nearest skeleton point.

    Exact (integers) via OpenCV's precise Euclidean distance transform. Without skeleton points every
    pixel gets the constant H² + W², larger than any real squared distance in the image.
    """
    skel = np.asarray(skel, bool)
    h, w = skel.shape
    if not skel.any():
        return np.full((h, w), float(h * h + w * w), np.float32)
    src = np.where(skel, 0, 255).astype(np.uint8)
    d = cv2.distanceTransform(src, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    # Squared distances between pixel centres are integers (< 2^17 here, exact in float32); rint removes
    # the sqrt round trip's error.
    d = cv2.multiply(d, d)
    return np.rint(d, out=d)
