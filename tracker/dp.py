"""Exact constrained dynamic programming for the minimal-energy stick figure (paper section 4).

Every joint angle α_j (j ≥ 1) couples three nodes, so the DP runs over stick states (position of a
stick's near node, position of its far node). For node k with parent s and host stick (a → b) — the
stick its angle is measured from, PARENT_STICK[k − 1] — the DP keeps

* G_k(P_s, P_k): e(s, k) + the messages hosted by stick s → k (+ [α0 ok] for the neck, k = 1), the
  minimal energy of the sticks hosted below s → k given that stick;
* M_k(P_a, P_b) = min_{P_k} [G_k(P_s, P_k) : α_{k−1} ok], where s is a or b (b for every stick but the
  upper arms, whose host is the trunk 1 → 6 and whose parent node is 1).

So M_thigh, M_upper_arm (P1, P6) are summed into G_6(P1, P6) = T, M_trunk(P0, P1) into G_1, and the
total at the head is min_{P1} G_1(P0, P1). Messages are computed leaves first (legs, arms, trunk, neck)
and the figure is recovered by backtracking from the best head position. solve_subtrees runs the same
sums on the subtrees below one node when the rest of the figure is fixed (the legs below a fitted hip).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from tracker import stick_energy as stick_energy_module
from tracker.bounded_cache import BoundedCache
from tracker.figure import N_NODES, N_STICKS, PARENT, PARENT_STICK, wrap_deg
from tracker.stick_energy import pair_energy_table, stick_energies, stick_energy

__all__ = ["Constraints", "DPResult", "SearchArea", "clear_caches", "descendants", "solve", "solve_subtrees",
           "stick_energy"]

# Children before their host stick, legs then arms then trunk then neck (the paper's order).
_ORDER = (10, 8, 9, 7, 5, 3, 4, 2, 6, 1)
# Far node of the stick that α_{k−1} is measured from.
_HOST = {k: PARENT_STICK[k - 1] + 1 for k in range(2, N_NODES)}
_HOSTED = {b: tuple(k for k in _ORDER if _HOST.get(k) == b) for b in range(1, N_NODES)}
# Per node, the hosted messages of its own children (its subtree) and the others (the upper arms at the hip).
_HOSTED_SPLIT = {
    k: (tuple(c for c in _HOSTED[k] if PARENT[c] == k), tuple(c for c in _HOSTED[k] if PARENT[c] != k))
    for k in range(1, N_NODES)
}
# Summed in _HOSTED order: the children must come first for own and G to be the same partial sums.
assert all(_HOSTED[k] == sum(_HOSTED_SPLIT[k], ()) for k in _HOSTED_SPLIT)
_ROW_OFFSET = 1000.0  # separates the rows' angle ranges (−180, 540] in one sorted array
_TOL = 1e-9  # degrees: queries with a child angle this close to a window end are decided exactly


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


class _once:
    """functools.cached_property without its lock (Python 3.11 takes one on every first access, which
    the tracker makes for ~50 new areas a frame): the value goes into the instance __dict__."""

    def __init__(self, fn: Callable) -> None:
        self.fn = fn
        self.name = fn.__name__

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        value = obj.__dict__[self.name] = self.fn(obj)
        return value


@dataclass(frozen=True)
class SearchArea:
    """Candidate positions of one node: the grid origin + step·(col, row), rows × cols points."""

    origin: tuple[float, float]
    step: float
    shape: tuple[int, int]

    @property
    def size(self) -> int:
        return self.shape[0] * self.shape[1]

    def xs(self) -> np.ndarray:
        """x coordinates of the grid columns (cached, read-only)."""
        return self._xs

    def ys(self) -> np.ndarray:
        """y coordinates of the grid rows (cached, read-only)."""
        return self._ys

    def points(self) -> np.ndarray:
        """(rows·cols, 2) candidate positions (x, y), row-major (cached, read-only)."""
        return self._points

    @property
    def integral(self) -> bool:
        """Origin and step are (not too large) integers, so every coordinate and difference is exact."""
        flag = self.__dict__.get("_integral")
        if flag is None:
            flag = all(float(c).is_integer() and abs(c) < 2.0**40 for c in (*self.origin, self.step))
            self.__dict__["_integral"] = flag
        return flag

    def __hash__(self) -> int:
        """The fields' hash, as the dataclass's, kept (areas key the stick and geometry caches)."""
        h = self.__dict__.get("_hash")
        if h is None:
            h = self.__dict__["_hash"] = hash((self.origin, self.step, self.shape))
        return h

    # Computed once per area and only when asked for (the tracker asks many times per frame), stored
    # outside the dataclass fields (in the instance __dict__, frozen or not); the arrays are read-only so
    # that no caller can change a shared copy.
    @_once
    def _xs(self) -> np.ndarray:
        return _read_only(self.origin[0] + self.step * np.arange(self.shape[1], dtype=np.float64))

    @_once
    def _ys(self) -> np.ndarray:
        return _read_only(self.origin[1] + self.step * np.arange(self.shape[0], dtype=np.float64))

    @_once
    def _points(self) -> np.ndarray:
        rows, cols = self.shape
        return _read_only(np.stack([np.tile(self._xs, rows), np.repeat(self._ys, cols)], axis=1))

    @classmethod
    def around(cls, center, radius: int, step: float = 1.0) -> SearchArea:
        """The (2r + 1)² grid of spacing step centred on center rounded to the pixel."""
        cx, cy = (float(round(float(c))) for c in center)
        side = 2 * int(radius) + 1
        return cls((cx - radius * step, cy - radius * step), float(step), (side, side))


@dataclass(frozen=True)
class Constraints:
    """Plausible ranges: lengths (10, 2) px and angles α (10, 2) degrees per stick; [-180, 180] is free."""

    lengths: np.ndarray
    angles: np.ndarray
    direction: int = 1
    spacing: float = 1.0
    nominal: np.ndarray | None = None  # (10,) lengths h_j: energy = h_j × mean P (see stick_energy)

    def samples(self) -> list[int]:
        """Samples n_j per stick: enough for one per ``spacing`` px at the longest allowed length."""
        return list(self._samples)

    @_once
    def _samples(self) -> tuple[int, ...]:
        """Once per Constraints (frozen; the tracker asks for them in every solve)."""
        longest = np.max(np.asarray(self.lengths, dtype=np.float64)[:N_STICKS], axis=1) / self.spacing
        return tuple(max(2, math.ceil(float(v))) for v in longest)


@dataclass
class DPResult:
    """The optimal figure, its energy (inf if infeasible), per-stick energies and per-node cost tables."""

    nodes: np.ndarray
    energy: float
    stick_energy: np.ndarray
    tables: list[np.ndarray]
    index: np.ndarray
    state: tuple | None = None  # (G tables, θ tables, angle bounds) of the solve, for `descendants`


def _angle_ok(theta: np.ndarray, theta_from: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """lo ≤ wrap(θ − θ_from) ≤ hi, evaluated exactly as figure.angles_from_nodes does."""
    a = wrap_deg(theta - theta_from)
    return (a >= lo) & (a <= hi)


def _is_free(lo: float, hi: float) -> bool:
    return lo <= -180.0 and hi >= 180.0


def window_min_dense(
    values: np.ndarray, theta: np.ndarray, query: np.ndarray, lo: float, hi: float
) -> np.ndarray:
    """out[r, j] = min_c values[r, c] over the c with lo ≤ wrap(theta[r, c] − query[r, j]) ≤ hi.

    The reference: one (R, J, m) masked minimum.
    """
    if _is_free(lo, hi):
        return np.broadcast_to(values.min(axis=1)[:, None], query.shape).copy()
    ok = _angle_ok(theta[:, None, :], query[:, :, None], lo, hi)
    return np.where(ok, values[:, None, :], np.inf).min(axis=2)


def _sparse_table(v: np.ndarray, longest: int) -> np.ndarray:
    """(K, R·W) range minima of the rows of v (R, W), flat: level k at i holds min v.flat[i : i + 2^k].

    Levels go up to the longest range queried; entries whose span leaves their row are never read.
    """
    n_levels = max(1, int(longest).bit_length())
    table = np.empty((n_levels, v.size))
    table[0] = v.ravel()
    span = 1
    for k in range(1, n_levels):
        table[k, -span:] = table[k - 1, -span:]
        np.minimum(table[k - 1, :-span], table[k - 1, span:], out=table[k, :-span])
        span *= 2
    return table


def _wrap_difference(theta: np.ndarray, query: np.ndarray, within: bool = False) -> np.ndarray:
    """wrap_deg(θ − query) (broadcast), bit for bit; large arrays without np.mod when both lie in ±180°
    (within: known to, e.g. θ tables, which figure.orientation makes; else checked).

    wrap_deg is 180 − mod(180 − a, 360); for x = 180 − a in [−360, 720), mod(x, 360) is x + 360 below
    0 (the very addition numpy's floor-mod makes), x − 360 from 360 on (exact, as fmod is) and x
    between: comparisons and one add replace the division, which costs more on large arrays (on small
    ones the extra calls cost more than they save).
    """
    a = np.subtract(theta, query)
    np.subtract(180.0, a, out=a)
    if a.size < _MOD_FREE_SIZE or not (within or (
        -180.0 <= min(theta.min(), query.min()) and max(theta.max(), query.max()) <= 180.0
    )):
        np.mod(a, 360.0, out=a)
    elif not (0.0 <= a.min() and a.max() < 360.0):  # (most often every x is between: none to move)
        below, above = a < 0.0, a >= 360.0  # both taken before either is moved
        np.add(a, 360.0, out=a, where=below)
        np.subtract(a, 360.0, out=a, where=above)  # x + (−360.0) and x − 360.0 are the same float
    return np.subtract(180.0, a, out=a)


_MOD_FREE_SIZE = 1024  # elements; measured on one core: below this np.mod is the cheaper way


def _window_min_masked(
    values: np.ndarray, theta: np.ndarray, query: np.ndarray, lo: float, hi: float, within: bool = False
) -> np.ndarray:
    """:func:`window_min_dense` with the same arithmetic (see _wrap_difference): for few queries."""
    a = _wrap_difference(theta[:, None, :], query[:, :, None], within)
    ok = a >= lo
    ok &= a <= hi
    return np.where(ok, values[:, None, :], np.inf).min(axis=2)


# Below this many (row, query, child) triples, or with one query per row, the masked minimum is cheaper
# than sorting and range tables (measured on one core at the tracker's area sizes).
_DENSE_TRIPLES = 6000


@functools.lru_cache(maxsize=64)
def _row_offsets(n_rows: int, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(R, 1) per row of a flat (R, width) layout: its key offset r·_ROW_OFFSET, its first flat index and
    its last (read-only; the DP asks for the same few shapes in every solve)."""
    row_off = _read_only((np.arange(n_rows) * _ROW_OFFSET)[:, None])
    base = _read_only((np.arange(n_rows) * width)[:, None])
    return row_off, base, _read_only(base + (width - 1))


_SORTED = BoundedCache(512)  # id(read-only θ table) → (θ, order, keys)


def _sorted_angles(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(gather, keys): flat indices that lay each row out sorted by θ and doubled, (R·2m,), and the flat
    search keys at those places (sorted θ + row offset, the second copy +360°).

    They depend on θ alone, and a stick's θ table recurs with its geometry (see _stick_geometry): for a
    read-only table they are kept, keyed by its identity (the entry holds the table, so the id stays its).
    """
    cacheable = not theta.flags.writeable and theta.size <= _GEOMETRY_MAX_PAIRS
    hit = _SORTED.get(id(theta)) if cacheable else None
    if hit is not None and hit[0] is theta:
        _SORTED.move_to_end(id(theta))
        return hit[1], hit[2]
    n_rows, m = theta.shape
    order = np.argsort(theta, axis=1)
    xs = np.take_along_axis(theta, order, axis=1)
    row_off = _row_offsets(n_rows, 2 * m)[0]
    keys = np.concatenate([xs + row_off, xs + (row_off + 360.0)], axis=1).ravel()
    flat = order + (np.arange(n_rows) * m)[:, None]
    gather = np.concatenate([flat, flat], axis=1).ravel()
    if cacheable:
        _SORTED.put(id(theta), (theta, gather, keys))
    return gather, keys


def window_min(values: np.ndarray, theta: np.ndarray, query: np.ndarray, lo: float, hi: float,
               within: bool = False) -> np.ndarray:
    """Same as :func:`window_min_dense`, in O(R·(m + J)·log m) by range-minimum queries.

    Per row the children sorted by θ (the list doubled, +360°) put each query's feasible set in one
    contiguous range; a sparse table answers its minimum. Queries with a child angle within _TOL of a
    window end (where rounding could differ from the exact predicate) are recomputed densely. Small
    problems (few queries per row) take the masked minimum instead: both are the minimum over the same
    feasible set, so the result is identical. within: θ and query are known to lie in ±180° (θ tables).
    """
    if _is_free(lo, hi):
        return np.broadcast_to(values.min(axis=1)[:, None], query.shape).copy()
    if query.shape[1] == 1 or values.size * query.shape[1] <= _DENSE_TRIPLES:
        return _window_min_masked(values, theta, query, lo, hi, within)
    lo, hi = max(lo, -180.0), min(hi, 180.0)
    if lo > hi:
        return np.full(query.shape, np.inf)
    n_rows, m = values.shape
    width = 2 * m
    gather, keys = _sorted_angles(theta)
    row_off, base, row_end = _row_offsets(n_rows, width)
    start = query + lo  # only guides the search: into (−180, 180], exactness comes from the risky check
    start = np.where(start > 180.0, start - 360.0, start)
    start = np.where(start <= -180.0, start + 360.0, start) + row_off
    end = start + (hi - lo)
    i0 = np.searchsorted(keys, start, side="left")  # flat indices
    i1 = np.minimum(np.searchsorted(keys, end, side="right") - 1, i0 + (m - 1))
    # A child angle this close to a window end may be judged differently by the exact predicate.
    risky = (np.abs(keys[np.minimum(i0, row_end)] - start) < _TOL)
    risky |= np.abs(keys[np.maximum(i0 - 1, base)] - start) < _TOL
    risky |= np.abs(keys[np.maximum(i1, base)] - end) < _TOL
    risky |= np.abs(keys[np.minimum(i1 + 1, row_end)] - end) < _TOL
    length = i1 - i0 + 1
    # Levels only up to the longest range asked for (a narrow window needs few): the same minima.
    table = _sparse_table(values.ravel()[gather].reshape(n_rows, width), max(1, int(length.max())))
    level = np.frexp(np.maximum(length, 1))[1] - 1  # floor(log2(length))
    lin = table.ravel()
    plane = level * table.shape[1]
    first = lin[plane + np.minimum(i0, row_end)]
    out = np.minimum(first, lin[plane + np.maximum(i1 + 1 - (1 << level), base)])
    out[length <= 0] = np.inf
    if risky.any():
        r, j = np.nonzero(risky)
        ok = _angle_ok(theta[r], query[r, j][:, None], lo, hi)
        out[r, j] = np.where(ok, values[r], np.inf).min(axis=1)
    return out


WindowMin = Callable[[np.ndarray, np.ndarray, np.ndarray, float, float], np.ndarray]


def _window_min_of_tables(values: np.ndarray, theta: np.ndarray, query: np.ndarray, lo: float,
                          hi: float) -> np.ndarray:
    """window_min for the DP's messages, whose θ and queries are θ tables (in ±180°, unchecked)."""
    return window_min(values, theta, query, lo, hi, within=True)


def _message(k: int, g: np.ndarray, theta: list, bounds: list, wmin: WindowMin) -> np.ndarray:
    """M_k(P_a, P_b) over the host stick a → b: min over P_k of G_k with α_{k−1} in range."""
    b = _HOST[k]
    lo, hi = bounds[k - 1]
    if PARENT[k] == b:
        return wmin(g, theta[k], theta[b].T, lo, hi).T
    return wmin(g, theta[k], theta[b], lo, hi)


def _best_child(k: int, pos: list, g: list, theta: list, bounds: list) -> int:
    """Backtracking: the P_k that attains M_k at the chosen host stick."""
    b = _HOST[k]
    lo, hi = bounds[k - 1]
    row = pos[PARENT[k]]
    vals = g[k][row]
    if not _is_free(lo, hi):
        vals = np.where(_angle_ok(theta[k][row], theta[b][pos[PARENT[b]], pos[b]], lo, hi), vals, np.inf)
    return int(np.argmin(vals))


def _add_all(base: np.ndarray, terms: list) -> np.ndarray:
    """base + terms[0] + terms[1] + … in that order, in a new array (base itself when there are none)."""
    if not terms:
        return base
    out = base + terms[0]
    for t in terms[1:]:
        out += t
    return out


def _run_dp(
    energy: list, theta: list, areas: Sequence[SearchArea], constraints: Constraints, wmin: WindowMin
) -> DPResult:
    """Min-sum over stick states given per-stick energy tables energy[k] (|A(parent)|, |A(k)|).

    The tables are only read (a leaf's G is its table itself); every sum is formed in the same order.
    """
    bounds = np.asarray(constraints.angles, dtype=np.float64).tolist()  # [lo, hi] per angle, as floats
    g: list = [None] * N_NODES
    msg: list = [None] * N_NODES
    own: list = [None] * N_NODES  # energy of node k's own subtree (figure tree) given its stick
    for k in _ORDER:
        base = energy[k]
        if k == 1 and not _is_free(*bounds[0]):
            base = base.copy()
            base[~_angle_ok(theta[1], 0.0, *bounds[0])] = np.inf
        children, others = _HOSTED_SPLIT[k]  # the messages of k's children come first in _HOSTED
        own[k] = _add_all(base, [msg[c] for c in children])
        g[k] = _add_all(own[k], [msg[c] for c in others])
        if k != 1:
            msg[k] = _message(k, g[k], theta, bounds, wmin)
    total = g[1].min(axis=1)
    tables = [total.reshape(areas[0].shape)]
    tables += [own[k].min(axis=0).reshape(areas[k].shape) for k in range(1, N_NODES)]
    if not np.isfinite(total).any():
        return DPResult(
            np.full((N_NODES, 2), np.nan), math.inf, np.full(N_STICKS, np.nan), tables,
            np.full(N_NODES, -1, dtype=np.int64),
        )
    pos = [0] * N_NODES
    pos[0] = int(np.argmin(total))
    pos[1] = int(np.argmin(g[1][pos[0]]))
    for k in reversed(_ORDER[:-1]):
        pos[k] = _best_child(k, pos, g, theta, bounds)
    nodes = _area_points(areas, pos)
    sticks = np.array([energy[k][pos[PARENT[k]], pos[k]] for k in range(1, N_NODES)])
    return DPResult(nodes, float(total[pos[0]]), sticks, tables, np.array(pos, dtype=np.int64),
                    (g, theta, bounds))


def _area_points(areas: Sequence[SearchArea], pos: Sequence[int]) -> np.ndarray:
    """(11, 2) the chosen points; points()[i] is (xs[i mod cols], ys[i div cols]), no grid is built."""
    return np.array([[a.xs()[i % a.shape[1]], a.ys()[i // a.shape[1]]]
                     for a, i in zip(areas, pos, strict=True)])


def descendants(result: DPResult, areas: Sequence[SearchArea], fixed: dict[int, int]) -> np.ndarray:
    """(11, 2) the figure with some nodes moved to other candidates (fixed: node → index in its area) and
    every node whose stick or angle they change re-chosen optimally given them (the solve's backtracking).

    Exact for the subtrees: the tables[k] of a solve are min over k's subtree, and this is the argmin
    that attains them, so e.g. knees picked from those tables get the ankles their values assumed."""
    g, theta, bounds = result.state
    pos = [int(i) for i in result.index]
    moved = set(fixed)
    for k, i in fixed.items():
        pos[k] = int(i)
    for k in reversed(_ORDER[:-1]):  # parents before children
        if k not in fixed and {PARENT[k], _HOST[k], PARENT[_HOST[k]]} & moved:
            pos[k] = _best_child(k, pos, g, theta, bounds)
            moved.add(k)
    return _area_points(areas, pos)


def _stick_tables(
    field: np.ndarray, a: SearchArea, b: SearchArea, spec: tuple, method: str
) -> tuple[np.ndarray, np.ndarray]:
    """(energy, θ) tables (|A(a)|, |A(b)|) of one stick a → b: energy inf where the length is out of range.

    spec: (samples n, outside value, nominal length or None, min length, max length, direction).
    Both tables are made read-only: the DP copies before it adds to them, and a stick cache shares them.
    """
    n, outside, h, lo, hi, direction = spec
    if method == "fast":
        table = pair_energy_table(field, a.xs(), a.ys(), b.xs(), b.ys(), n, outside, h)
    else:
        table = np.array([[stick_energy(field, p, q, n, outside, h) for q in b.points()] for p in a.points()])
    if a.size * b.size > _GEOMETRY_MAX_PAIRS:  # too big to keep (_geometry_key): the test per offset
        length, theta, flat = _offset_geometry(a, b, direction)
        out = ((length < lo) | (length > hi))[flat]  # a bool per pair: less to gather than a length
        theta = _read_only(theta[flat])
    else:
        length, theta = _stick_geometry(a, b, direction)
        out = _out_of_range(length, lo, hi)
    np.copyto(table, np.inf, where=out)  # (the table is this call's own)
    table.setflags(write=False)
    return table, theta


def _sparse_stick_tables(
    field: np.ndarray, a: SearchArea, b: SearchArea, spec: tuple, rows: np.ndarray | None,
    host: tuple | None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_stick_tables` of method "sparse": the definition (stick_energies, pairwise's floats) on the
    pairs a figure can use, inf elsewhere: length in range, a's candidate reached (rows: a bool each, None
    for all) and, given host = (θ of the host stick per candidate of a, from its one near candidate, and
    the angle's range), the angle in range (the DP's own test, _angle_ok)."""
    n, outside, h, lo, hi, direction = spec
    length, theta = (_pair_geometry if a.size * b.size > _GEOMETRY_MAX_PAIRS else _stick_geometry)(
        a, b, direction)
    ok = (length >= lo) & (length <= hi)
    if rows is not None:
        ok &= rows[:, None]
    i, j = np.nonzero(ok)
    if host is not None:
        theta_from, (angle_lo, angle_hi) = host
        keep = _angle_ok(theta[i, j], theta_from[i], angle_lo, angle_hi)
        i, j = i[keep], j[keep]
    table = np.full(ok.shape, np.inf)
    table[i, j] = stick_energies(field, a.points()[i], b.points()[j], n, outside, h)
    table.setflags(write=False)
    theta.setflags(write=False)
    return table, theta


# (id(read-only length table), lo, hi) → (table, mask); a mask is at most _GEOMETRY_MAX_PAIRS bytes
_OUT_OF_RANGE = BoundedCache(1024)


def _out_of_range(length: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Bool mask of the lengths outside [lo, hi]; kept for a cached (read-only) length table, which recurs
    with its geometry, as do the held length ranges (by identity: the entry holds the table)."""
    key = (id(length), lo, hi)
    hit = _OUT_OF_RANGE.get(key)
    if hit is not None and hit[0] is length:
        _OUT_OF_RANGE.move_to_end(key)
        return hit[1]
    out = _read_only((length < lo) | (length > hi))
    if not length.flags.writeable:
        _OUT_OF_RANGE.put(key, (length, out))
    return out


def _stick_theta(a: SearchArea, b: SearchArea, direction: int) -> np.ndarray:
    """The θ table :func:`_stick_tables` gives for a → b in that direction (read-only)."""
    if a.size * b.size > _GEOMETRY_MAX_PAIRS:
        _, theta, flat = _offset_geometry(a, b, direction)
        return _read_only(theta[flat])
    return _stick_geometry(a, b, direction)[1]


# (relative geometry, direction) → (length, θ). Pairs kept in all (length and θ, 16 bytes a pair: 64 MB):
# a run's distinct relative placements recur (the bundled scene's ~1000 hold ~1.2 M pairs); fewer kept
# misses.
_GEOMETRY = BoundedCache(1 << 22, lambda entry: entry[0].size)
_GEOMETRY_MAX_PAIRS = 20000  # larger tables are rare and cost more to keep than to recompute


def _geometry_key(a: SearchArea, b: SearchArea, direction: int) -> tuple | None:
    """A key that fixes the (length, θ) tables of a → b exactly, or None for tables too big to keep.

    On integer grids (integer origins and steps, the tracker's) every q − p is an exact integer, so the
    tables depend only on the shapes, steps and the offset between the two origins: a stick that keeps
    its shape and relative placement from frame to frame reuses them.
    """
    if a.size * b.size > _GEOMETRY_MAX_PAIRS:
        return None
    if not (a.integral and b.integral):
        return (a, b, direction)
    return (a.shape, a.step, b.shape, b.step, b.origin[0] - a.origin[0], b.origin[1] - a.origin[1], direction)


def _pair_geometry(a: SearchArea, b: SearchArea, direction: int) -> tuple[np.ndarray, np.ndarray]:
    """(length, θ) tables of every pair, each computed once per distinct (Δx, Δy) and gathered."""
    length, theta, flat = _offset_geometry(a, b, direction)
    return length[flat], theta[flat]


def _offset_geometry(
    a: SearchArea, b: SearchArea, direction: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(length, θ) per distinct offset (Δx, Δy), flat, and each pair's index into them, (|A(a)|, |A(b)|).

    Δx depends on the two columns only and Δy on the two rows, and on grids of one step most pairs share
    their offset: sqrt and arctan2 run on the distinct offsets (as contiguous arrays, like the full
    tables' would be), so every entry is the same float as computing it pair by pair.
    """
    if a.integral and b.integral and a.step == b.step and a.size and b.size:
        # Integer grids of one step: Δx = bx0 − ax0 + step·(j − i) exactly, so the offsets are a range.
        step = a.step
        ux = (b.xs()[0] - a.xs()[-1]) + step * np.arange(a.shape[1] + b.shape[1] - 1, dtype=np.float64)
        uy = (b.ys()[0] - a.ys()[-1]) + step * np.arange(a.shape[0] + b.shape[0] - 1, dtype=np.float64)
        flat = _pair_index(a, b, None, None, ux.size)
    else:
        ux, ix = np.unique(b.xs()[None, :] - a.xs()[:, None], return_inverse=True)  # q − p per column pair
        uy, iy = np.unique(b.ys()[None, :] - a.ys()[:, None], return_inverse=True)  # … per row pair
        flat = _pair_index(a, b, iy, ix, ux.size)
    ox = np.empty((uy.size, ux.size))
    ox[...] = ux
    oy = np.empty((uy.size, ux.size))
    oy[...] = uy[:, None]
    length = np.sqrt(ox * ox + oy * oy).ravel()
    theta = np.degrees(np.arctan2(direction * ox, oy)).ravel()
    return length, theta, flat


_PAIR_INDEX = BoundedCache(64)  # (shapes, offset indices) → (|A(a)|, |A(b)|) indices


def _pair_index(
    a: SearchArea, b: SearchArea, iy: np.ndarray | None, ix: np.ndarray | None, n_x: int
) -> np.ndarray:
    """Index of each pair's offset in the (distinct Δy, distinct Δx) table, cached by the offset indices.

    iy, ix None: grids of one integer step, where the offset of rows (i, j) is j − i + rows(a) − 1 (and
    likewise for columns), so the indices depend on the shapes alone and a handful serve a whole run.
    """
    ru, rv, cu, cv = a.shape[0], b.shape[0], a.shape[1], b.shape[1]
    key = (a.shape, b.shape, n_x) if iy is None else (a.shape, b.shape, n_x, iy.tobytes(), ix.tobytes())
    flat = _PAIR_INDEX.get(key)
    if flat is not None:
        _PAIR_INDEX.move_to_end(key)
        return flat
    if iy is None:
        iy = np.arange(rv)[None, :] - np.arange(ru)[:, None] + (ru - 1)
        ix = np.arange(cv)[None, :] - np.arange(cu)[:, None] + (cu - 1)
    flat = (iy.reshape(ru, 1, rv, 1) * n_x + ix.reshape(1, cu, 1, cv)).reshape(a.size, b.size)
    flat.setflags(write=False)
    _PAIR_INDEX.put(key, flat)
    return flat


def _stick_geometry(a: SearchArea, b: SearchArea, direction: int) -> tuple[np.ndarray, np.ndarray]:
    """(|A(a)|, |A(b)|) read-only stick lengths |q − p| and orientations θ (figure.orientation), cached."""
    key = _geometry_key(a, b, direction)
    hit = None if key is None else _GEOMETRY.get(key)
    if hit is not None:
        _GEOMETRY.move_to_end(key)
        return hit
    length, theta = _pair_geometry(a, b, direction)
    length.setflags(write=False)
    theta.setflags(write=False)
    if key is not None:
        _GEOMETRY.put(key, (length, theta))
    return length, theta


def clear_caches() -> None:
    """Empty the module caches (stick geometry, length masks, θ sort orders, bilinear weights): e.g. to time
    a cold solve.

    They only ever return what a recomputation would, so clearing them changes no result.
    """
    _GEOMETRY.clear()
    _PAIR_INDEX.clear()
    _SORTED.clear()
    _OUT_OF_RANGE.clear()
    stick_energy_module.clear_lerp_cache()


def _validate(potential: np.ndarray, areas: Sequence[SearchArea], method: str) -> np.ndarray:
    potential = np.asarray(potential)
    if potential.ndim != 2:
        raise ValueError("potential must be a 2D array")
    if len(areas) != N_NODES:
        raise ValueError(f"need {N_NODES} search areas, got {len(areas)}")
    if method not in ("fast", "pairwise", "sparse"):
        raise ValueError(f"unknown method {method!r}")
    return potential


def _energy_tables(
    potential: np.ndarray, areas: Sequence[SearchArea], constraints: Constraints, method: str,
    sticks: Sequence[int], unary: Sequence[np.ndarray | None] | None,
    stick_potentials: dict[int, np.ndarray] | None, stick_cache: dict | None,
    stick_costs: dict[int, Callable[[np.ndarray], np.ndarray]] | None,
) -> tuple[list, list, list]:
    """(energy with the unary and stick costs, θ, image energy) tables of the given sticks (by far node
    k; None for the others), a node's unary cost added to the stick ending at it (the head's to the
    neck's rows)."""
    outside = float(potential.max())
    lengths = np.asarray(constraints.lengths, dtype=np.float64)
    nominal = [None] * N_STICKS if constraints.nominal is None else [float(h) for h in constraints.nominal]
    samples = constraints.samples()
    energy: list = [None] * N_NODES
    theta: list = [None] * N_NODES
    reach: list = [None] * N_NODES  # "sparse": per node, the candidates some figure reaches (None: all)
    bounds = np.asarray(constraints.angles, dtype=np.float64).tolist()
    direction = constraints.direction
    for k in sticks:
        field = potential if stick_potentials is None else stick_potentials.get(k, potential)
        a, b = areas[PARENT[k]], areas[k]
        # The energy does not depend on the walking direction (θ does): the two directions' trackers
        # share a stick's energy table where their areas coincide, each with its own θ.
        spec = (samples[k - 1], outside, nominal[k - 1], float(lengths[k - 1, 0]), float(lengths[k - 1, 1]))
        key = (id(field), a, b, *spec, method)
        if method == "sparse":  # (its tables depend on the areas above: not cached)
            host = _HOST.get(k)
            single = host == PARENT[k] and theta[host] is not None and theta[host].shape[0] == 1
            energy[k], theta[k] = _sparse_stick_tables(
                field, a, b, (*spec, direction), reach[PARENT[k]],
                (theta[host][0], bounds[k - 1]) if single and not _is_free(*bounds[k - 1]) else None)
            reach[k] = np.isfinite(energy[k]).any(axis=0)
            continue
        hit = None if stick_cache is None else stick_cache.get(key)
        if hit is not None and hit[0] is field:
            energy[k] = hit[1]
            theta[k] = hit[2].get(direction)
            if theta[k] is None:
                theta[k] = hit[2][direction] = _stick_theta(a, b, direction)
            continue
        energy[k], theta[k] = _stick_tables(field, a, b, (*key[3:-1], direction), method)
        if stick_cache is not None:
            stick_cache[key] = (field, energy[k], {direction: theta[k]})  # holds field: its id stays unique
    image_energy = energy
    own_copy = set()  # tables already replaced by a sum of their own (the shared ones stay untouched)
    if unary is not None:
        energy = list(energy)
        for k in range(N_NODES):
            if unary[k] is None:
                continue
            cost = np.asarray(unary[k], dtype=np.float64).reshape(-1)
            j, term = (1, cost[:, None]) if k == 0 else (k, cost[None, :])
            if j in own_copy:
                energy[j] += term
            else:
                energy[j] = energy[j] + term
                own_copy.add(j)
    for k, cost in (stick_costs or {}).items():
        energy = list(energy) if energy is image_energy else energy
        if k not in own_copy:
            energy[k] = energy[k].copy()  # (a shared table stays untouched)
            own_copy.add(k)
        add_to = getattr(cost, "add_to", None)  # a cost that adds itself where it is not 0
        if add_to is None:
            energy[k] += cost(theta[k])
        else:
            add_to(energy[k], theta[k])
    return energy, theta, image_energy


def solve(
    potential: np.ndarray, areas: Sequence[SearchArea], constraints: Constraints, method: str = "fast",
    unary: Sequence[np.ndarray | None] | None = None,
    stick_potentials: dict[int, np.ndarray] | None = None,
    stick_cache: dict | None = None,
    stick_costs: dict[int, Callable[[np.ndarray], np.ndarray]] | None = None,
) -> DPResult:
    """The minimal-energy figure with all stick lengths and joint angles in range (exact DP).

    method "fast": vectorised pair-energy tables and range-minimum angle windows; "pairwise": the
    reference, one scalar stick_energy call per pair and dense angle windows. Both give the same figure.
    "sparse": pairwise's energies (the definition, float64) on the pairs a figure can use only (length in
    range from a reachable candidate; the angle in range where the host stick has one near candidate) and
    fast's windows: for wide searches, where few pairs can be. Its figure is pairwise's; its cost tables,
    minima over the pairs kept, are never below pairwise's.
    unary: optional per-node costs over each area (shape area.shape), added to the total energy — the
    tracker's prior that a node stays near its prediction; tree-structured, so the DP stays exact.
    The reported stick_energy excludes them. stick_potentials: a field of its own for the stick ending at
    node k (e.g. one that keeps a leg off the valley the other leg already explains).
    stick_cache: a dict the caller keeps across solves on the same, unchanged fields; a stick whose two
    areas, samples, length range and direction recur reuses its energy and angle tables from it (the same
    arrays, so the result is identical).
    stick_costs: per stick (by its far node k) a cost of its orientation θ (figure.orientation), added
    to its energy table like unary (e.g. a shank lying flat); pairwise, so the DP stays exact. A cost with
    an ``add_to(table, θ)`` method adds itself in place instead (the same sums).
    """
    potential = _validate(potential, areas, method)
    energy, theta, image_energy = _energy_tables(potential, areas, constraints, method, range(1, N_NODES),
                                                 unary, stick_potentials, stick_cache, stick_costs)
    wmin = window_min_dense if method == "pairwise" else _window_min_of_tables
    result = _run_dp(energy, theta, areas, constraints, wmin)
    if (unary is not None or stick_costs) and np.isfinite(result.energy):
        pos = result.index
        result.stick_energy = np.array([image_energy[k][pos[PARENT[k]], pos[k]] for k in range(1, N_NODES)])
    return result


def _subtree(root: int) -> tuple[int, ...]:
    """The nodes below root in the figure tree, in _ORDER (children before their hosts)."""
    below = {root}
    for k in range(1, N_NODES):  # PARENT[k] < k: parents are met first
        if PARENT[k] in below:
            below.add(k)
    return tuple(k for k in _ORDER if k in below and k != root)


def solve_subtrees(
    potential: np.ndarray, areas: Sequence[SearchArea], constraints: Constraints, root: int,
    method: str = "fast", unary: Sequence[np.ndarray | None] | None = None,
    stick_potentials: dict[int, np.ndarray] | None = None,
    stick_costs: dict[int, Callable[[np.ndarray], np.ndarray]] | None = None,
    stick_cache: dict | None = None,
) -> DPResult:
    """:func:`solve` when every node but those below ``root`` has one candidate (the legs below a fitted
    hip): only the sticks below root are tabled and minimised, the others merely checked against their
    length and angle ranges. The nodes, index, tables and state below root are those solve gives (the
    same sums in the same order), and so is whether the figure is feasible; energy and stick_energy
    cover the sticks below root only (NaN elsewhere), with their unary and stick costs. stick_cache: as
    solve's (the same tables for the same sticks).
    """
    potential = _validate(potential, areas, method)
    if not 1 <= root < N_NODES:
        raise ValueError(f"root must be a node 1 … {N_NODES - 1}, got {root}")
    below = _subtree(root)
    fixed = [k for k in range(N_NODES) if k not in below]
    if any(areas[k].size != 1 for k in fixed):
        raise ValueError(f"every node outside the subtrees of node {root} needs a single candidate")
    if unary is not None and any(unary[k] is not None for k in fixed):
        raise ValueError("unary costs are only for the nodes below root")
    if stick_costs and any(k not in below for k in stick_costs):
        raise ValueError("stick costs are only for the sticks below root")
    energy, theta, image_energy = _energy_tables(potential, areas, constraints, method, below, unary,
                                                 stick_potentials, stick_cache, stick_costs)
    bounds = np.asarray(constraints.angles, dtype=np.float64).tolist()
    lengths = np.asarray(constraints.lengths, dtype=np.float64)
    feasible = True
    for k in fixed[1:]:  # the fixed sticks (fixed[0] is the head): in range where solve's would be finite
        length, theta[k] = _stick_geometry(areas[PARENT[k]], areas[k], constraints.direction)
        feasible &= bool(lengths[k - 1, 0] <= length[0, 0] <= lengths[k - 1, 1])
    if not _is_free(*bounds[0]):
        feasible &= bool(_angle_ok(theta[1], 0.0, *bounds[0])[0, 0])
    for k in fixed[2:]:
        lo, hi = bounds[k - 1]
        feasible &= _is_free(lo, hi) or bool(_angle_ok(theta[k], theta[_HOST[k]], lo, hi)[0, 0])
    wmin = window_min_dense if method == "pairwise" else _window_min_of_tables
    g: list = [None] * N_NODES
    msg: list = [None] * N_NODES
    own: list = [None] * N_NODES
    for k in below:
        children, others = _HOSTED_SPLIT[k]
        own[k] = _add_all(energy[k], [msg[c] for c in children])
        g[k] = _add_all(own[k], [msg[c] for c in others])
        msg[k] = _message(k, g[k], theta, bounds, wmin)
    tops = [k for k in below if PARENT[k] == root]
    total = _add_all(msg[tops[0]], [msg[k] for k in tops[1:]]).reshape(-1)[0] if feasible else math.inf
    tables = [np.full(a.shape, np.nan) for a in areas]
    for k in below:
        tables[k] = own[k].min(axis=0).reshape(areas[k].shape)
    pos = [0] * N_NODES
    if not np.isfinite(total):
        return DPResult(np.full((N_NODES, 2), np.nan), math.inf, np.full(N_STICKS, np.nan), tables,
                        np.full(N_NODES, -1, dtype=np.int64))
    for k in reversed(below):
        pos[k] = _best_child(k, pos, g, theta, bounds)
    sticks = np.full(N_STICKS, np.nan)
    for k in below:
        sticks[k - 1] = image_energy[k][pos[PARENT[k]], pos[k]]
    return DPResult(_area_points(areas, pos), float(total), sticks, tables, np.array(pos, dtype=np.int64),
                    (g, theta, bounds))
