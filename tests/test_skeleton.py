"""Montanari distance and skeleton: closed form, slow references, rectangle, disc, monotonicity in K."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from tracker.skeleton import quasi_euclidean_distance, significance, skeleton

SQRT2 = math.sqrt(2.0)


def random_shape(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """A union of a few random rectangles and discs (may touch the image border), plus some noise."""
    m = np.zeros((h, w), bool)
    yy, xx = np.mgrid[:h, :w]
    for _ in range(rng.integers(1, 4)):
        if rng.random() < 0.5:
            y0, x0 = rng.integers(-2, h), rng.integers(-2, w)
            m[max(y0, 0) : y0 + rng.integers(2, h), max(x0, 0) : x0 + rng.integers(2, w)] = True
        else:
            cy, cx, r = rng.uniform(0, h), rng.uniform(0, w), rng.uniform(1.5, min(h, w) / 2)
            m |= (yy - cy) ** 2 + (xx - cx) ** 2 <= r * r
    m ^= rng.random((h, w)) < 0.03
    return m


def closed_form_distance(mask: np.ndarray) -> np.ndarray:
    """min over background b (the image padded by one ring of background) of max + (√2 − 1)·min."""
    h, w = mask.shape
    padded = np.pad(mask, 1)
    by, bx = np.nonzero(~padded)
    out = np.zeros((h, w))
    for y, x in zip(*np.nonzero(mask), strict=True):
        ay, ax = np.abs(by - (y + 1)), np.abs(bx - (x + 1))
        out[y, x] = np.min(np.maximum(ay, ax) + (SQRT2 - 1) * np.minimum(ay, ax))
    return out


def dijkstra_distance(mask: np.ndarray) -> np.ndarray:
    """Shortest 8-connected path to the background (outside the image included), steps 1 and √2."""
    h, w = mask.shape
    dist = np.full((h + 2, w + 2), np.inf)
    heap = []
    for y in range(h + 2):
        for x in range(w + 2):
            if not (1 <= y <= h and 1 <= x <= w and mask[y - 1, x - 1]):
                dist[y, x] = 0.0
                heap.append((0.0, y, x))
    heapq.heapify(heap)
    while heap:
        dv, y, x = heapq.heappop(heap)
        if dv > dist[y, x]:
            continue
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                ny, nx = y + dy, x + dx
                if (dy or dx) and 0 <= ny < h + 2 and 0 <= nx < w + 2:
                    nd = dv + (SQRT2 if dy and dx else 1.0)
                    if nd < dist[ny, nx] - 1e-12:
                        dist[ny, nx] = nd
                        heapq.heappush(heap, (nd, ny, nx))
    return dist[1:-1, 1:-1]


def reference_skeleton(dist: np.ndarray, k: float) -> np.ndarray:
    """Per-pixel loop: d(P) − max_Q (d(Q) − |PQ|) > K, with a 1e-9 tolerance for float ties."""
    h, w = dist.shape
    out = np.zeros((h, w), bool)
    for y in range(h):
        for x in range(w):
            if dist[y, x] <= 0:
                continue
            best = -math.inf
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    if dy or dx:
                        ny, nx = y + dy, x + dx
                        dq = dist[ny, nx] if 0 <= ny < h and 0 <= nx < w else 0.0
                        best = max(best, dq - (SQRT2 if dy and dx else 1.0))
            out[y, x] = dist[y, x] - best > k + 1e-9
    return out


@pytest.mark.parametrize("seed", range(30))
def test_distance_matches_closed_form_and_dijkstra(seed: int) -> None:
    rng = np.random.default_rng(seed)
    mask = random_shape(rng, int(rng.integers(3, 25)), int(rng.integers(3, 25)))
    d = quasi_euclidean_distance(mask)
    assert d.dtype == np.float32 and d.shape == mask.shape
    assert np.all(d[~mask] == 0)
    np.testing.assert_allclose(d, closed_form_distance(mask), atol=1e-5, rtol=0)
    np.testing.assert_allclose(d, dijkstra_distance(mask), atol=1e-5, rtol=0)


def test_distance_equal_paths_compare_equal() -> None:
    # In a big square every pixel on a diagonal ring has d = a + b√2 reached by many paths.
    mask = np.zeros((61, 61), bool)
    mask[5:56, 5:56] = True
    d = quasi_euclidean_distance(mask)
    assert np.array_equal(d, d.T) and np.array_equal(d, d[::-1, ::-1])
    ref = closed_form_distance(mask)
    # Pixels with the same exact value (same (a, b)) carry bit-identical float32 distances.
    for v in np.unique(np.round(ref, 9)):
        assert np.unique(d[np.isclose(ref, v, atol=1e-9)]).size == 1


def test_distance_empty_and_full() -> None:
    assert np.all(quasi_euclidean_distance(np.zeros((5, 7), bool)) == 0)
    full = quasi_euclidean_distance(np.ones((5, 7), bool))  # outside the image is background
    np.testing.assert_allclose(full[2], [1, 2, 3, 3, 3, 2, 1])


@pytest.mark.parametrize("seed", range(40))
@pytest.mark.parametrize("k", [0.0, 0.3, 0.5, 1.0])
def test_skeleton_matches_slow_reference(seed: int, k: float) -> None:
    rng = np.random.default_rng(1000 + seed)
    mask = random_shape(rng, int(rng.integers(3, 22)), int(rng.integers(3, 22)))
    ref_d = dijkstra_distance(mask)
    assert np.array_equal(skeleton(quasi_euclidean_distance(mask), k), reference_skeleton(ref_d, k))


@pytest.mark.parametrize("seed", range(20))
def test_raising_k_never_adds_points(seed: int) -> None:
    rng = np.random.default_rng(2000 + seed)
    d = quasi_euclidean_distance(random_shape(rng, 40, 40))
    s = significance(d)
    assert np.all(s >= 0) and np.all(s[d == 0] == 0)
    prev = skeleton(d, 0.0)
    for k in (0.1, 0.25, 0.4142, 0.5, 0.75, 1.0, 1.5, 2.0):
        cur = skeleton(d, k)
        assert not np.any(cur & ~prev)
        prev = cur


def segment_distance(py: np.ndarray, px: np.ndarray, a: tuple[float, float], b: tuple[float, float]):
    """Euclidean distance of points (py, px) to the segment a–b (points as (y, x))."""
    ay, ax = a
    vy, vx = b[0] - ay, b[1] - ax
    t = np.clip(((py - ay) * vy + (px - ax) * vx) / (vy * vy + vx * vx), 0, 1)
    return np.hypot(py - ay - t * vy, px - ax - t * vx)


@pytest.mark.parametrize("thickness", [7, 8, 11, 12, 20])
@pytest.mark.parametrize("length", [30, 47])
def test_rectangle_skeleton_is_its_midline_without_spurs(thickness: int, length: int) -> None:
    h, w = thickness + 6, length + 6
    mask = np.zeros((h, w), bool)
    y0, x0 = 3, 3
    mask[y0 : y0 + thickness, x0 : x0 + length] = True
    skel = skeleton(quasi_euclidean_distance(mask), 0.5)
    half = thickness // 2
    mid_rows = [y0 + half] if thickness % 2 else [y0 + half - 1, y0 + half]
    # The midline: the middle row(s) over the columns at least half the thickness from the ends.
    for r in mid_rows:
        assert skel[r, x0 + half : x0 + length - half].all()
    # Spur length: how far skeleton points lie from the midline segment (centre line of the middle rows).
    yc = y0 + (thickness - 1) / 2
    py, px = np.nonzero(skel)
    spur = segment_distance(py, px, (yc, x0 + half), (yc, x0 + length - 1 - half))
    assert spur.max() <= 2.0
    # At K = 0 the 45° corner branches are there (s = √2 − 1 on them), so K = 0.5 is what removes them.
    skel0 = skeleton(quasi_euclidean_distance(mask), 0.0)
    assert skel0[y0 + 1, x0 + 1] and skel0[y0 + 2, x0 + 2]


@pytest.mark.parametrize("radius", [2.5, 3, 4.5, 6, 8, 10.3, 13, 17, 22, 30, 30.7])
def test_centred_disc_skeleton_is_its_centre(radius: float) -> None:
    # Digital disc x² + y² ≤ r² centred on a pixel: at K = 0.5 the skeleton is exactly the centre pixel,
    # plus, for integer r, the 4 one-pixel "pips" (±r, 0), (0, ±r) of the digitised rim: each is a
    # protrusion whose own unit disc is maximal (s = 1 there), so it is correct that they stay.
    n = int(2 * radius) + 7
    c = n // 2
    yy, xx = np.mgrid[:n, :n]
    mask = (yy - c) ** 2 + (xx - c) ** 2 <= radius * radius
    skel = skeleton(quasi_euclidean_distance(mask), 0.5)
    expected = np.zeros_like(skel)
    expected[c, c] = True
    if float(radius).is_integer():
        r = int(radius)
        expected[[c - r, c + r, c, c], [c, c, c - r, c + r]] = True
    assert np.array_equal(skel, expected)


@pytest.mark.parametrize("seed", range(60))
def test_off_centre_disc_skeleton_stays_near_centre(seed: int) -> None:
    # Sub-pixel centres: the digitised disc is no longer symmetric, and the skeleton's inner points
    # (d > 1, i.e. not rim pips) wander up to ~2.9 px from the true centre (measured over 400 random
    # discs, r in [2.5, 30]); the bound asserted is 3 px, and the maximum of d is always included.
    rng = np.random.default_rng(3000 + seed)
    radius = rng.uniform(2.5, 30)
    n = int(2 * radius) + 7
    cy, cx = n // 2 + rng.uniform(-0.5, 0.5, 2)
    yy, xx = np.mgrid[:n, :n]
    mask = (yy - cy) ** 2 + (xx - cx) ** 2 <= radius * radius
    d = quasi_euclidean_distance(mask)
    skel = skeleton(d, 0.5)
    assert skel[np.unravel_index(np.argmax(d), d.shape)]
    inner = skel & (d > 1)
    py, px = np.nonzero(inner)
    assert np.hypot(py - cy, px - cx).max() <= 3.0


def neighbour_loop_significance(dist: np.ndarray) -> np.ndarray:
    """s(P) by a max over the 8 neighbours one at a time, in float64 (outside the image d = 0)."""
    h, w = dist.shape
    pad = np.pad(dist.astype(np.float64), 1)
    best = np.full((h, w), -np.inf)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy or dx:
                step = SQRT2 if dy and dx else 1.0
                np.maximum(best, pad[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w] - step, out=best)
    s = dist - best
    s[(dist <= 0) | (s < 1e-4)] = 0.0
    return s.astype(np.float32)


@pytest.mark.parametrize("seed", range(20))
def test_significance_equals_the_neighbour_loop_bit_for_bit(seed: int) -> None:
    # The max is taken over straight and diagonal neighbours first and the step subtracted after:
    # exact, as subtracting a constant rounds monotonically. Any distance field, not only Montanari's.
    rng = np.random.default_rng(4000 + seed)
    d = quasi_euclidean_distance(random_shape(rng, 40, 40))
    assert np.array_equal(significance(d), neighbour_loop_significance(d))
    field = (rng.random((30, 35)) * 20).astype(np.float32) * (rng.random((30, 35)) < 0.7)
    assert np.array_equal(significance(field), neighbour_loop_significance(field))


def float64_propagation(mask: np.ndarray) -> np.ndarray:
    """The distance as it was propagated before the uint16 path: exact integers a·2^30 + b·round(√2·2^30)
    in float64, 3×3 erosions until nothing changes (the reference the uint16 sums must reproduce)."""
    import cv2

    scale, diag, big = float(2**30), float(round(SQRT2 * 2**30)), float(2**52)
    cross = np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]], np.uint8)
    xkernel = np.array([[1, 0, 1], [0, 0, 0], [1, 0, 1]], np.uint8)
    out = np.zeros(mask.shape, np.float32)
    if not mask.any():
        return out
    d = np.pad(np.where(mask, big, 0.0), 1)
    while True:
        new = np.minimum(np.minimum(cv2.erode(d, cross) + scale, cv2.erode(d, xkernel) + diag), d)
        if np.array_equal(new, d):
            break
        d = new
    return (d[1:-1, 1:-1] / scale).astype(np.float32)


def test_uint16_step_sums_order_every_path_as_its_length() -> None:
    """a·169 + b·239 has the sign of a + b·√2 for all |a|, |b| < 239 (and is 0 only at 0), so the shortest
    path in the uint16 sums is the shortest path (distances < 161 take at most 160 steps of each kind)."""
    p, q = np.meshgrid(np.arange(-238, 239), np.arange(-238, 239))
    true_sign = np.sign(p + q * SQRT2)
    assert np.array_equal(np.sign(p * 169 + q * 239), true_sign)
    assert np.count_nonzero(true_sign == 0) == 1


@pytest.mark.parametrize("seed", range(6))
def test_distance_equals_the_float64_propagation_bit_for_bit(seed: int) -> None:
    """Random shapes, rendered silhouettes, and solid blocks either side of the uint16 path's 320 px limit
    (the widest distance there is 160.5; wider boxes take the float64 path)."""
    from tracker.scene import SceneParams, render_scene
    from tracker.silhouette import segment

    rng = np.random.default_rng(seed)
    masks = [random_shape(rng, *rng.integers(3, 90, 2)) for _ in range(12)]
    scene = render_scene(SceneParams(n_frames=4, seed=seed))
    masks += [segment(f, scene.background)[1] for f in scene.frames]
    side = 318 + seed  # 318 … 323: both paths, and a block that fills its image (the outside is background)
    masks += [np.ones((side, side + 5), bool), np.pad(np.ones((side, side), bool), 2)]
    for m in masks:
        got, want = quasi_euclidean_distance(m), float64_propagation(m)
        assert got.dtype == want.dtype and np.array_equal(got, want), m.shape
