"""Stick energy: the midpoint-rule line integral of the potential field P along a stick.

``e(p, q) = |q − p| / n · Σ_{s<n} P(p + (s + ½)/n · (q − p))`` with P sampled bilinearly in float64
and ``P = outside`` beyond the image. With a nominal length h the factor |q − p| becomes h: the
energy is then h × the mean potential along the stick and no longer rewards a stick for being short.
:func:`stick_energy` is the definition (one stick); :func:`pair_energy_table` computes it for every
pair of two axis-aligned grids at once, its products in float32 (half the time of float64 on the
tracker's biggest step): it agrees with the definition to float32 rounding (see pair_rtol), and the DP
is exact for the tables it is given.
"""

from __future__ import annotations

import math

import numpy as np

from .bounded_cache import BoundedCache

TABLE_DTYPE = np.float32  # products of pair_energy_table; the potential is float32 already
_U32 = 2.0**-24  # unit roundoff of float32


def pair_rtol(n: int) -> float:
    """Relative error bound of a pair_energy_table entry of n samples against stick_energy.

    Each sample adds 4 terms w_y·P·w_x: the two weights and P are rounded to float32 once each (3u),
    the horizontal product and its 2-term sum 2u, the vertical product u, and the sum of the 2n
    vertical terms at most (2n − 1)u: |err| ≤ (2n + 6)·u·Σ|terms| to first order, and Σ|terms| is the
    entry itself for P ≥ 0 (float64 rounding, ~1e-16 n, is far below).
    """
    return (2 * n + 6) * _U32


def sample_fractions(n: int) -> np.ndarray:
    """The n midpoint-rule fractions (s + ½)/n along a stick."""
    return (np.arange(n) + 0.5) / n


def bilinear(potential: np.ndarray, x: np.ndarray, y: np.ndarray, outside: float) -> np.ndarray:
    """P at real positions (x, y), bilinear between pixel centres, the image extended by ``outside``.

    The four corner pixels of every position are read in one gather (float64; ``outside`` beyond the
    image) and combined as (1 − fy)·[(1 − fx)·P00 + fx·P01] + fy·[(1 − fx)·P10 + fx·P11].
    """
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = x - x0
    fy = y - y0
    c = x0.astype(np.int64)
    r = y0.astype(np.int64)
    h, w = potential.shape
    if r.size and 0 <= min(r.min(), c.min()) and r.max() < h - 1 and c.max() < w - 1:  # all inside
        flat = (r * w + c)[None] + np.array([0, 1, w, w + 1])[(slice(None),) + (None,) * r.ndim]
        p00, p01, p10, p11 = potential.ravel().take(flat).astype(np.float64)
    else:
        rows = np.array([r, r, r + 1, r + 1])
        cols = np.array([c, c + 1, c, c + 1])
        inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
        vals = potential[np.clip(rows, 0, h - 1), np.clip(cols, 0, w - 1)].astype(np.float64)
        p00, p01, p10, p11 = np.where(inside, vals, outside)
    top = (1.0 - fx) * p00 + fx * p01
    bot = (1.0 - fx) * p10 + fx * p11
    return (1.0 - fy) * top + fy * bot


def stick_energy(potential: np.ndarray, p, q, n: int, outside: float, nominal: float | None = None) -> float:
    """Energy of the stick p → q sampled at n midpoints: the scalar definition every method matches."""
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    d = q - p
    t = sample_fractions(n)
    x = p[0] + t * d[0]
    y = p[1] + t * d[1]
    length = np.sqrt(d[0] * d[0] + d[1] * d[1]) if nominal is None else nominal
    return float(length / n * np.sum(bilinear(potential, x, y, outside)))


def stick_energies(potential: np.ndarray, p: np.ndarray, q: np.ndarray, n: int, outside: float,
                   nominal: float | None = None) -> np.ndarray:
    """:func:`stick_energy` of every stick p[i] → q[i] ((P, 2) each) at once, bit for bit: the same float64
    operations per sample, each stick's n samples summed as one row (in blocks that stay in cache)."""
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    d = q - p
    t = sample_fractions(n)
    length = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) if nominal is None else np.full(len(p), nominal)
    out = np.empty(len(p))
    block = max(1, _BLOCK_SAMPLES // n)
    for i in range(0, len(p), block):
        s = slice(i, i + block)
        x = p[s, :1] + t * d[s, :1]
        y = p[s, 1:] + t * d[s, 1:]
        out[s] = length[s] / n * np.sum(bilinear(potential, x, y, outside), axis=1)
    return out


_BLOCK_SAMPLES = 16384  # samples per block of stick_energies (its float64 temporaries: ~128 kB each)


def _axis_weights(a: np.ndarray, b: np.ndarray, t: np.ndarray):
    """Per sample s and grid-coordinate pair (i, k): window start, floor offset in it, fraction, window size.

    The sample coordinate a_i + t_s (b_k − a_i) depends on one axis only, so bilinear weights separate.
    """
    pos = a[None, :, None] + t[:, None, None] * (b[None, None, :] - a[None, :, None])  # (S, |a|, |b|)
    base = np.floor(pos)
    frac = pos - base
    base = base.astype(np.int64).reshape(len(t), -1)
    start = base.min(axis=1)
    size = int((base.max(axis=1) - start).max()) + 2
    return start, base - start[:, None], frac.reshape(len(t), -1), size


def _lerp_matrix(offset: np.ndarray, frac: np.ndarray, size: int) -> np.ndarray:
    """(S, size, K) TABLE_DTYPE weights: column k of sample s holds 1 − frac at offset[s, k] and frac at
    offset + 1 (each formed in float64 and rounded once, as a cast of the float64 matrix would)."""
    s, k = offset.shape
    w = np.zeros(s * size * k, dtype=TABLE_DTYPE)
    flat = ((np.arange(s)[:, None] * size + offset) * k + np.arange(k)).ravel()
    w[flat] = 1.0 - frac.ravel()
    w[flat + k] = frac.ravel()  # never one of the flat entries (one per sample and column): 0 + frac
    return w.reshape(s, size, k)


def _lerp_elements(entry: tuple) -> int:
    return entry[3].size


# (axis a, axis b, n) bytes → (starts, …, lerp matrix, size). Matrix elements kept in all (128 MB of
# float32): the relative axes of a run recur (the bundled scene's ~600 take ~70 MB; a quarter of this
# budget missed one lookup in six on a second pass, the legs' large ones one in four).
_LERP = BoundedCache(1 << 25, _lerp_elements)
_LERP_MAX_ELEMENTS = 1 << 17  # bigger ones hardly recur and would flush the rest …
# … but a wide search's few do (a lost leg searched again from the hip: two sticks' axes at one step, a
# few placements; ~16 MB each, zero-filled anew on every call): a small cache of their own
_LERP_BIG = BoundedCache(1 << 24, _lerp_elements)  # elements (64 MB of float32)


def _axis_lerp(a: np.ndarray, b: np.ndarray, n: int) -> tuple[int, int, np.ndarray, np.ndarray, int]:
    """One axis's bilinear weights, cached: (lowest window start, highest, (S, size) index of each
    sample's window rows relative to the lowest start, (S, size, |a|·|b|) lerp matrix, window size).

    They depend only on the two axes' coordinates and n, and a shift of both by whole pixels only
    shifts the window starts: they are computed for the axes less ⌊a[0]⌋ (exact on the tracker's
    whole-number grids, else to float64 rounding), whose offsets recur from frame to frame, and cached
    by those relative axes' exact bytes. They are read-only: every caller shares them.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    shift = math.floor(a[0]) if a.size else 0
    if shift:
        a, b = a - shift, b - shift
    key = (a.tobytes(), b.tobytes(), int(n))
    for cache in (_LERP, _LERP_BIG):
        hit = cache.get(key)
        if hit is not None:
            cache.move_to_end(key)
            lo, hi, rel, weights, size = hit
            return lo + shift, hi + shift, rel, weights, size
    start, offset, frac, size = _axis_weights(a, b, sample_fractions(n))
    weights = _lerp_matrix(offset, frac, size)
    lo, hi = int(start.min()), int(start.max())
    rel = (start - lo)[:, None] + np.arange(size)
    rel.setflags(write=False)
    weights.setflags(write=False)
    out = (lo, hi, rel, weights, size)
    if weights.size <= _LERP_MAX_ELEMENTS:
        _LERP.put(key, out)
    elif weights.size <= _LERP_BIG.budget // 2:
        _LERP_BIG.put(key, out)
    return lo + shift, hi + shift, rel, weights, size


def clear_lerp_cache() -> None:
    """Empty the caches of per-axis bilinear weights and window indices (results do not depend on them)."""
    _LERP.clear()
    _LERP_BIG.clear()
    _WINDOW.clear()


def _block(potential: np.ndarray, r0: int, c0: int, rows: int, cols: int, outside: float) -> np.ndarray:
    """TABLE_DTYPE P[r0 : r0 + rows, c0 : c0 + cols], ``outside`` where the block leaves the image."""
    h, w = potential.shape
    out = np.full((rows, cols), outside, dtype=TABLE_DTYPE)
    ra, rb = max(r0, 0), min(r0 + rows, h)
    ca, cb = max(c0, 0), min(c0 + cols, w)
    if ra < rb and ca < cb:
        out[ra - r0 : rb - r0, ca - c0 : cb - c0] = potential[ra:rb, ca:cb]
    return out


def pair_energy_table(
    potential: np.ndarray,
    xs_u: np.ndarray, ys_u: np.ndarray, xs_v: np.ndarray, ys_v: np.ndarray,
    n: int, outside: float, nominal: float | None = None,
) -> np.ndarray:
    """(|A(u)|, |A(v)|) stick energies for every pair of two grids (x coordinates xs, y coordinates ys).

    A sample's x depends only on the two grid columns and its y only on the two grid rows, so the
    bilinear weights separate: per sample s, energy sums are WY_s · window_s · WX_sᵀ over a small window
    of P. The horizontal side is one batched product, the vertical side and the sum over s one GEMM.
    """
    r0, r1, rows, vert, n_r = _axis_lerp(ys_u, ys_v, n)  # vert: (S, n_r, Ru·Rv)
    c0, c1, cols, lerp_c, n_c = _axis_lerp(xs_u, xs_v, n)  # (S, n_c, Cu·Cv)
    block = _block(potential, r0, c0, r1 - r0 + n_r, c1 - c0 + n_c, outside)
    win = block.ravel().take(_window_index(rows, cols, block.shape[1]))  # (S, n_r, n_c)
    horiz = win @ lerp_c  # (S, n_r, Cu·Cv)
    total = vert.reshape(-1, vert.shape[2]).T @ horiz.reshape(-1, horiz.shape[2])  # (Ru·Rv, Cu·Cv)
    ru, rv, cu, cv = len(ys_u), len(ys_v), len(xs_u), len(xs_v)
    if nominal is not None:
        scale = nominal / n
    else:
        dx = (xs_v[None, :] - xs_u[:, None])[None, :, None, :]  # (1, Cu, 1, Cv)
        dy = (ys_v[None, :] - ys_u[:, None])[:, None, :, None]  # (Ru, 1, Rv, 1)
        scale = np.sqrt(dx * dx + dy * dy) / n
    # The DP sums the tables in float64: one pass widens, reorders to (Ru·Cu, Rv·Cv) and scales.
    out = np.empty((ru * cu, rv * cv))
    np.multiply(total.reshape(ru, rv, cu, cv).transpose(0, 2, 1, 3), scale,
                out=out.reshape(ru, cu, rv, cv), dtype=np.float64)
    return out


# (id rows, id cols, width) → (rows, cols, flat index). Index elements kept in all (64 MB of int64): one
# entry per pair of recurring axes (the bundled scene's ~960 take ~40 MB; 256 of them missed more than
# they hit).
_WINDOW = BoundedCache(1 << 23, lambda entry: entry[2].size)


def _window_index(rows: np.ndarray, cols: np.ndarray, width: int) -> np.ndarray:
    """(S, n_r, n_c) flat indices rows·width + cols of each sample's window in a block of that width.

    rows, cols are the lerp cache's read-only arrays, so the index recurs with them: kept by their
    identity (the entry holds both, so the ids stay theirs).
    """
    key = (id(rows), id(cols), width)
    hit = _WINDOW.get(key)
    if hit is not None and hit[0] is rows and hit[1] is cols:
        _WINDOW.move_to_end(key)
        return hit[2]
    flat = rows[:, :, None] * width + cols[:, None, :]
    if not rows.flags.writeable and not cols.flags.writeable:
        flat.setflags(write=False)
        _WINDOW.put(key, (rows, cols, flat))
    return flat


def pair_lengths(pts_u: np.ndarray, pts_v: np.ndarray) -> np.ndarray:
    """(|A(u)|, |A(v)|) distances between every pair of points, computed as the scalar energy does."""
    d = pts_v[None, :, :] - pts_u[:, None, :]
    return np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])
