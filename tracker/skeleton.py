"""Montanari's quasi-Euclidean distance transform and the thresholded skeleton of a silhouette.

The paper (Guo, Xu & Tsuji, Sec. 6) takes the skeleton "by Montanari algorithm" and suppresses
nonsignificant skeleton points with a threshold K of about 0.5; the distance is also reused for σ_k.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

SQRT2 = math.sqrt(2.0)

# The distance is propagated in float64 holding exact integers a·_SCALE + b·_DIAG (a straight and
# b diagonal steps): integer sums are associative, so every path with the same (a, b) gives the
# same value, and with _SCALE = 2^30 the order of distinct a + b·√2 is kept for distances < 26000.
_SCALE = float(2**30)
_DIAG = float(round(SQRT2 * 2**30))
_BIG = float(2**52)
_CROSS = np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]], np.uint8)
_XKERNEL = np.array([[1, 0, 1], [0, 0, 0], [1, 0, 1]], np.uint8)

# Tolerance for comparing float32 distances: rounding errors are < 4e-5 for d < 1000, while a
# genuinely nonzero difference p + q·√2 of such distances is > 2e-4 for them.
EPS = 1e-4


def quasi_euclidean_distance(mask: np.ndarray) -> np.ndarray:
    """Montanari's distance of every foreground pixel to the background (float32, background 0).

    d(P) is the shortest 8-connected path to a background pixel with steps 1 (horizontal/vertical) and
    √2 (diagonal), i.e. min over background b of max(|dx|, |dy|) + (√2 − 1)·min(|dx|, |dy|); pixels
    outside the image count as background.
    """
    fg = np.asarray(mask).astype(bool)
    if fg.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {fg.shape}")
    out = np.zeros(fg.shape, np.float32)
    rows = np.flatnonzero(fg.any(axis=1))
    if rows.size == 0:
        return out
    cols = np.flatnonzero(fg.any(axis=0))
    y0, y1, x0, x1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    # Bounding box padded by one background pixel (which also stands for the outside of the image).
    d = np.zeros((y1 - y0 + 2, x1 - x0 + 2), np.float64)
    d[1:-1, 1:-1] = np.where(fg[y0:y1, x0:x1], _BIG, 0.0)
    new, diag = np.empty_like(d), np.empty_like(d)
    while True:
        cv2.erode(d, _CROSS, dst=new)
        cv2.erode(d, _XKERNEL, dst=diag)
        new += _SCALE
        diag += _DIAG
        np.minimum(new, diag, out=new)
        np.minimum(new, d, out=new)
        if np.array_equal(new, d):
            break
        d, new = new, d
    out[y0:y1, x0:x1] = d[1:-1, 1:-1] / _SCALE
    return out


def significance(dist: np.ndarray) -> np.ndarray:
    """s(P) = d(P) − max over the 8 neighbours Q of (d(Q) − |PQ|), on foreground pixels (else 0).

    s ≥ 0 by the triangle inequality; s > 0 iff P's maximal disc is not inside a neighbour's disc, and
    s is how far it sticks out. Values below EPS (float32 rounding of ties) are returned as 0.
    """
    dist = np.asarray(dist)
    out = np.zeros(dist.shape, np.float32)
    rows = np.flatnonzero((dist > 0).any(axis=1))
    if rows.size == 0:
        return out
    cols = np.flatnonzero((dist > 0).any(axis=0))
    y0, y1, x0, x1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    h, w = y1 - y0, x1 - x0
    # Foreground bounding box padded by 1; outside the image is background (d = 0).
    pad = np.zeros((h + 2, w + 2), np.float64)
    pad[1:-1, 1:-1] = dist[y0:y1, x0:x1]
    d = pad[1:-1, 1:-1]
    # max over the neighbours of d(Q) − |PQ|, as the max over the straight and over the diagonal ones
    # less their step: x ↦ x − c rounds monotonically, so that is exactly the max of the differences
    rows = np.maximum(pad[:, :-2], pad[:, 2:])  # left/right neighbours, for every padded row
    straight = np.maximum(np.maximum(pad[:-2, 1:-1], pad[2:, 1:-1]), rows[1:-1])
    straight -= 1.0
    diagonal = np.maximum(rows[:-2], rows[2:])
    diagonal -= SQRT2
    best = np.maximum(straight, diagonal, out=straight)
    s = d - best
    s[(d <= 0) | (s < EPS)] = 0.0
    out[y0:y1, x0:x1] = s
    return out


def skeleton(dist: np.ndarray, k: float = 0.5) -> np.ndarray:
    """Skeleton of the silhouette whose quasi-Euclidean distance is ``dist``, thresholded at K.

    Criterion (evaluated with tolerance EPS, so exact ties count as equal)::

        P ∈ skeleton  ⇔  d(P) > 0  and  d(P) − max_{Q ∈ N8(P)} (d(Q) − |PQ|) > K,

    equivalently d(Q) < d(P) + |PQ| − K for all 8 neighbours Q. At K = 0 this is the set of centres
    of maximal discs; K ≈ 0.5 (the paper's value) drops the 45° corner spurs, whose s is √2 − 1.
    """
    d = np.asarray(dist)
    return (d > 0) & (significance(d) > k + EPS)
