"""Montanari's quasi-Euclidean distance transform and the thresholded skeleton of a silhouette.

The paper (Guo, Xu & Tsuji, Sec. 6) takes the skeleton "by Montanari algorithm" and suppresses
nonsignificant skeleton points with a threshold K of about 0.5; the distance is also reused for σ_k.
"""

from __future__ import annotations

import functools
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


# The same propagation in uint16 for silhouettes up to _SMALL px across: a straight step counts _S16, a
# diagonal one _D16 (239/169, a convergent of √2: a·169 + b·239 orders the a + b·√2 of all |a|, |b| < 239
# as they are, so every pixel's shortest path has the same (a, b)); its distance is < 161, its sum < 27500,
# and a table gives each sum's float32 distance as the float64 one.
_S16, _D16 = 169, 239
_UNREACHED = 65535 - _D16  # not yet reached: + a step stays ≤ 65535, and above every real sum
_SMALL = 320


@functools.cache
def _distance_of_sum16() -> np.ndarray:
    """float32 distance a + b·√2 (as the float64 propagation rounds it) of each uint16 sum a·_S16 + b·_D16."""
    out = np.full(65536, np.nan, np.float32)
    for b in range(_S16):  # b < _S16: each sum below 65535 is one (a, b)
        a = np.arange((65534 - b * _D16) // _S16 + 1)
        out[a * _S16 + b * _D16] = (a * _SCALE + b * _DIAG) / _SCALE
    return out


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
    if min(y1 - y0, x1 - x0) <= _SMALL:  # every distance ≤ (min side + 1) / 2 < 161
        out[y0:y1, x0:x1] = _distance_of_sum16()[_propagate16(fg[y0:y1, x0:x1])]
        return out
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


def _propagate16(fg: np.ndarray) -> np.ndarray:
    """uint16 sums a·_S16 + b·_D16 of the shortest paths from a bool box's pixels to its background or
    beyond its edges: the float64 propagation's steps, each neighbour minimum taken over shifted views of
    the padded box (no border handling: its pad is background throughout). Unreached pixels hold
    _UNREACHED, so no sum exceeds 65535."""
    h, w = fg.shape
    a, b = np.zeros((h + 2, w + 2), np.uint16), np.zeros((h + 2, w + 2), np.uint16)
    a[1:-1, 1:-1] = fg
    a *= _UNREACHED
    pair = np.empty((h + 2, w), np.uint16)  # min of the left and right neighbours, on every padded row
    straight, diagonal = np.empty((h, w), np.uint16), np.empty((h, w), np.uint16)
    while True:
        np.minimum(a[:, :-2], a[:, 2:], out=pair)
        np.minimum(a[:-2, 1:-1], a[2:, 1:-1], out=straight)
        np.minimum(straight, pair[1:-1], out=straight)
        np.minimum(pair[:-2], pair[2:], out=diagonal)
        straight += _S16
        diagonal += _D16
        np.minimum(straight, diagonal, out=straight)
        inner = b[1:-1, 1:-1]
        np.minimum(straight, a[1:-1, 1:-1], out=inner)
        if np.array_equal(inner, a[1:-1, 1:-1]):
            return inner
        a, b = b, a


def significance(dist: np.ndarray) -> np.ndarray:
    """s(P) = d(P) − max over the 8 neighbours Q of (d(Q) − |PQ|), on foreground pixels (else 0).

    s ≥ 0 by the triangle inequality; s > 0 iff P's maximal disc is not inside a neighbour's disc, and
    s is how far it sticks out. Values below EPS (float32 rounding of ties) are returned as 0.
    """
    dist = np.asarray(dist)
    out = np.zeros(dist.shape, np.float32)
    found = significance_box(dist)
    if found is not None:
        out[found[1]] = found[0]
    return out


def significance_box(dist: np.ndarray) -> tuple[np.ndarray, tuple[slice, slice]] | None:
    """`significance` (float32) inside the bounding box of the positive distances, and that box (None
    when there is none): outside it s is 0."""
    x0, y0, w, h = cv2.boundingRect(np.ascontiguousarray(dist > 0).view(np.uint8))
    if w == 0:
        return None
    y1, x1 = y0 + h, x0 + w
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
    return s.astype(np.float32), (slice(y0, y1), slice(x0, x1))


def skeleton(dist: np.ndarray, k: float = 0.5) -> np.ndarray:
    """Skeleton of the silhouette whose quasi-Euclidean distance is ``dist``, thresholded at K.

    Criterion (evaluated with tolerance EPS, so exact ties count as equal)::

        P ∈ skeleton  ⇔  d(P) > 0  and  d(P) − max_{Q ∈ N8(P)} (d(Q) − |PQ|) > K,

    equivalently d(Q) < d(P) + |PQ| − K for all 8 neighbours Q. At K = 0 this is the set of centres
    of maximal discs; K ≈ 0.5 (the paper's value) drops the 45° corner spurs, whose s is √2 − 1.
    """
    d = np.asarray(dist)
    out = np.zeros(d.shape, bool)
    found = significance_box(d)  # (d > 0 only inside its box)
    if found is not None:
        s, box = found
        out[box] = (d[box] > 0) & (s > k + EPS)
    return out
