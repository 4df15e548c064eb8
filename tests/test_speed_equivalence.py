"""The speed-ups (caches, small-problem window minima) give bit-identical results to plain computation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tracker import dp, stick_energy
from tracker.body import ANGLE_RANGES
from tracker.dp import Constraints, SearchArea, solve, window_min, window_min_dense
from tracker.evaluation import track_scene
from tracker.figure import N_NODES, wrap_deg
from tracker.scene import SceneParams, render_scene
from tracker.stick_energy import pair_energy_table
from tracker.tracking import prior_costs


def _clear_caches() -> None:
    dp.clear_caches()
    assert not (dp._GEOMETRY or dp._PAIR_INDEX or dp._SORTED or dp._OUT_OF_RANGE or stick_energy._LERP
                or stick_energy._LERP_BIG)
    assert stick_energy._LERP.held == stick_energy._LERP_BIG.held == stick_energy._WINDOW.held == 0
    assert dp._GEOMETRY.held == 0


def _angles(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Random angles, a third of them on a 5° lattice so that window ends are hit exactly."""
    a = rng.uniform(-180, 180, shape)
    lattice = rng.random(shape) < 0.33
    a[lattice] = np.round(a[lattice] / 5) * 5
    return a


@pytest.mark.parametrize("rows, m, j", [(169, 289, 1), (9, 9, 9), (5, 7, 3), (49, 81, 25), (25, 49, 9)])
def test_window_min_paths_equal_dense(rows, m, j, monkeypatch):
    rng = np.random.default_rng(rows * 1000 + m + j)
    values = rng.random((rows, m))
    values[rng.random((rows, m)) < 0.2] = np.inf
    theta, query = _angles(rng, (rows, m)), _angles(rng, (rows, j))
    for lo, hi in [(-30.0, 60.0), (-180.0, 0.0), (0.0, 180.0), (10.0, 10.0), (-5.0, 135.0)]:
        ref = window_min_dense(values, theta, query, lo, hi)
        assert np.array_equal(window_min(values, theta, query, lo, hi), ref)
        assert np.array_equal(dp._window_min_masked(values, theta, query, lo, hi), ref)
        if j > 1:  # the sort and range-table path, forced
            monkeypatch.setattr(dp, "_DENSE_TRIPLES", 0)
            frozen = theta.copy()
            frozen.setflags(write=False)  # read-only: its sort order is cached; the second call reuses it
            assert np.array_equal(window_min(values, frozen, query, lo, hi), ref)
            assert np.array_equal(window_min(values, frozen, query, lo, hi), ref)
            monkeypatch.undo()


def test_search_area_arrays_cached_read_only():
    area = SearchArea((3.0, -2.0), 2.0, (3, 4))
    pts = area.points()
    assert pts is area.points() and not pts.flags.writeable
    xs = 3.0 + 2.0 * np.arange(4.0)
    ys = -2.0 + 2.0 * np.arange(3.0)
    assert np.array_equal(pts, np.stack([np.tile(xs, 3), np.repeat(ys, 4)], axis=1))
    assert area == SearchArea((3.0, -2.0), 2.0, (3, 4))  # the cache is no field


def test_lerp_cache_gives_the_same_table():
    rng = np.random.default_rng(1)
    potential = rng.random((60, 70)).astype(np.float32)
    a, b = SearchArea((20.0, 10.0), 2.0, (4, 5)), SearchArea((24.0, 40.0), 1.0, (3, 3))
    _clear_caches()
    cold = pair_energy_table(potential, a.xs(), a.ys(), b.xs(), b.ys(), 17, 1.0, 30.0)
    warm = pair_energy_table(potential, a.xs(), a.ys(), b.xs(), b.ys(), 17, 1.0, 30.0)
    assert np.array_equal(cold, warm)
    # a wide search's axis (a lost leg's, at a step of 4 px): its own small cache, the same table
    wide = rng.random((100, 200)).astype(np.float32)
    a, b = SearchArea((20.0, 10.0), 4.0, (3, 20)), SearchArea((4.0, 60.0), 4.0, (3, 40))
    cold = pair_energy_table(wide, a.xs(), a.ys(), b.xs(), b.ys(), 40, 1.0, 50.0)
    assert len(stick_energy._LERP_BIG) == 1 and stick_energy._LERP_BIG.held > stick_energy._LERP_MAX_ELEMENTS
    assert np.array_equal(cold, pair_energy_table(wide, a.xs(), a.ys(), b.xs(), b.ys(), 40, 1.0, 50.0))


def _problem(shift: tuple[float, float]):
    rng = np.random.default_rng(3)
    potential = rng.random((120, 100)).astype(np.float32)
    nodes = np.array([[50, 12], [50, 22], [54, 36], [46, 36], [57, 50], [43, 50], [50, 55],
                      [55, 75], [45, 75], [56, 98], [44, 98]], dtype=float) + np.array(shift)
    areas = [SearchArea.around(nodes[0], 1, 1.0)] + [SearchArea.around(p, 2, 2.0) for p in nodes[1:]]
    lengths = np.linalg.norm(nodes[1:] - nodes[[0, 1, 1, 2, 3, 1, 6, 6, 7, 8]], axis=1)
    cons = Constraints(np.stack([0.7 * lengths, 1.3 * lengths], axis=1), ANGLE_RANGES, 1, 1.5, lengths)
    unary = [rng.random(a.shape) * 0.1 for a in areas]
    return potential, areas, cons, unary


def test_solve_same_with_warm_caches_and_stick_cache():
    """Geometry, lerp and sort caches warmed by the same problem shifted by whole pixels, and the
    stick cache reused across two solves, leave every output bit-identical."""
    potential, areas, cons, unary = _problem((0.0, 0.0))
    _clear_caches()
    ref = solve(potential, areas, cons, unary=unary)
    solve(*_problem((3.0, -2.0))[:3], unary=unary)  # same relative geometry, other place
    cache: dict = {}
    for _ in range(2):
        got = solve(potential, areas, cons, unary=unary, stick_cache=cache)
        assert np.array_equal(got.nodes, ref.nodes) and got.energy == ref.energy
        assert np.array_equal(got.stick_energy, ref.stick_energy)
        assert all(np.array_equal(t, r) for t, r in zip(got.tables, ref.tables, strict=True))
    assert len(cache) == N_NODES - 1


def test_stick_cache_shared_by_both_walking_directions():
    """A stick's energy table is the same for either walking direction (its θ is not): solving one
    direction after the other on one stick cache gives each exactly its own uncached answer."""
    potential, areas, cons, unary = _problem((0.0, 0.0))
    backwards = dataclasses.replace(cons, direction=-1)
    _clear_caches()
    refs = [solve(potential, areas, c, unary=unary) for c in (cons, backwards)]
    cache: dict = {}
    for c, ref in zip((cons, backwards, cons), (*refs, refs[0]), strict=True):
        got = solve(potential, areas, c, unary=unary, stick_cache=cache)
        assert np.array_equal(got.nodes, ref.nodes, equal_nan=True) and got.energy == ref.energy
        assert all(np.array_equal(t, r) for t, r in zip(got.tables, ref.tables, strict=True))
    assert len(cache) == N_NODES - 1  # one entry per stick, holding both directions' θ
    assert {len(entry[2]) for entry in cache.values()} == {2}


def test_geometry_cache_stays_within_its_budget(monkeypatch):
    """The stick-geometry cache drops its least recently used tables beyond its budget (pairs held)."""
    potential, areas, cons, _ = _problem((0.0, 0.0))
    _clear_caches()
    solve(potential, areas, cons)
    full = dp._GEOMETRY.held
    assert full == sum(v[0].size for v in dp._GEOMETRY.values()) > 0
    monkeypatch.setattr(dp._GEOMETRY, "budget", full // 2)
    solve(*_problem((7.0, 3.0))[:3])  # the same relative placements elsewhere: all hits, nothing added
    assert dp._GEOMETRY.held == full
    moved = [SearchArea((a.origin[0] + i, a.origin[1]), a.step, a.shape) for i, a in enumerate(areas)]
    solve(potential, moved, cons)  # new relative placements: the budget evicts
    assert dp._GEOMETRY.held == sum(v[0].size for v in dp._GEOMETRY.values()) <= full // 2


def test_non_integer_grids_are_not_shared():
    """Fractional origins make q − p depend on where the grids are: they must not share tables."""
    potential, areas, cons, _ = _problem((0.0, 0.0))
    shifted = [SearchArea((a.origin[0] + 0.3, a.origin[1] + 0.7), a.step, a.shape) for a in areas]
    _clear_caches()
    ref = solve(potential, shifted, cons)
    _clear_caches()
    moved = [SearchArea((a.origin[0] + 1.3, a.origin[1] + 1.7), a.step, a.shape) for a in areas]
    solve(potential, moved, cons)
    got = solve(potential, shifted, cons)
    assert np.array_equal(got.nodes, ref.nodes) and got.energy == ref.energy


def test_tracking_repeats_exactly_with_warm_caches():
    scene = render_scene(SceneParams(n_frames=24))
    _clear_caches()
    first = track_scene(scene)
    second = track_scene(scene)  # every cache now holds the first run's tables
    assert [r.status for r in first] == [r.status for r in second]
    for a, b in zip(first, second, strict=True):
        assert np.array_equal(a.nodes, b.nodes, equal_nan=True)
        assert np.array_equal(a.alpha, b.alpha, equal_nan=True)
        assert a.energy == b.energy or (np.isnan(a.energy) and np.isnan(b.energy))


def _bits(a: np.ndarray) -> np.ndarray:
    """The float64 bit patterns (so −0.0 and 0.0 differ, as do NaNs of other payloads)."""
    return np.ascontiguousarray(a, dtype=np.float64).view(np.int64)


def _random_area(rng: np.random.Generator, step: float | None = None) -> SearchArea:
    """Integer origins (tracker-like) half of the time, else fractional ones; steps 1–3 or fractional."""
    shape = (int(rng.integers(1, 14)), int(rng.integers(1, 14)))
    if rng.random() < 0.5:
        origin = tuple(float(v) for v in rng.integers(-40, 300, 2))
        return SearchArea(origin, step or float(rng.integers(1, 4)), shape)
    origin = tuple(float(v) for v in rng.uniform(-40, 300, 2))
    return SearchArea(origin, step or float(rng.uniform(0.3, 3)), shape)


@pytest.mark.parametrize("same_step", [True, False])
def test_pair_geometry_equals_pair_by_pair(same_step):
    """Lengths and θ gathered from the distinct offsets are the floats computed for every pair."""
    rng = np.random.default_rng(7 + same_step)
    for _ in range(300):
        a = _random_area(rng)
        b = _random_area(rng, a.step if same_step else None)
        direction = int(rng.choice([-1, 1]))
        pa, pb = a.points(), b.points()
        dx = pb[None, :, 0] - pa[:, None, 0]
        dy = pb[None, :, 1] - pa[:, None, 1]
        length, theta = dp._pair_geometry(a, b, direction)
        assert np.array_equal(_bits(length), _bits(np.sqrt(dx * dx + dy * dy)))
        assert np.array_equal(_bits(theta), _bits(np.degrees(np.arctan2(direction * dx, dy))))


@pytest.mark.parametrize("size", [0, 5000])  # np.mod below _MOD_FREE_SIZE elements, comparisons above
def test_wrap_difference_is_wrap_deg_bit_for_bit(size):
    rng = np.random.default_rng(size)
    edges = np.array([-180.0, 180.0, 0.0, -0.0, 90.0, -90.0, 1e-300, -1e-300, 5e-324, 1e-14, -1e-14,
                      180 - 1e-13, -180 + 1e-13])
    edges = np.clip(np.concatenate([edges, np.nextafter(edges, 400), np.nextafter(edges, -400)]), -180, 180)
    theta = np.concatenate([edges, _angles(rng, (size,))])[None, :]
    query = np.concatenate([edges[::2], _angles(rng, (size // 100,))])[:, None]
    assert (theta.size * query.size < dp._MOD_FREE_SIZE) == (size == 0)
    assert np.array_equal(_bits(dp._wrap_difference(theta, query)), _bits(wrap_deg(theta - query)))
    wide = rng.uniform(-500, 500, (7, size + 2000))  # outside ±180°: the general arithmetic
    assert np.array_equal(_bits(dp._wrap_difference(wide, query[:7])), _bits(wrap_deg(wide - query[:7])))
    if size:  # differences all within ±180° (nothing to move by 360°), given as known or checked
        near = np.concatenate([edges[np.abs(edges) < 90], rng.uniform(-90, 90, size)])[None, :]
        close = np.clip(near.T[:40] + rng.uniform(-1e-13, 1e-13, (40, 1)), -90, 90)
        for within in (False, True):
            got = dp._wrap_difference(near, close, within)
            assert np.array_equal(_bits(got), _bits(wrap_deg(near - close)))


def test_samples_follow_their_definition():
    rng = np.random.default_rng(11)
    for _ in range(200):
        lengths = rng.uniform(0.5, 90, (10, 2))
        lengths[rng.random((10, 2)) < 0.3] = rng.integers(1, 60)
        spacing = float(rng.choice([1.0, 1.5, rng.uniform(0.2, 3)]))
        cons = Constraints(lengths, ANGLE_RANGES, 1, spacing)
        want = [max(2, int(np.ceil(float(np.max(lengths[j])) / spacing))) for j in range(10)]
        assert cons.samples() == want


def test_prior_costs_equal_the_per_point_definition():
    """The tracker's prior built from the grid axes is the per-point squared distance, bit for bit."""
    rng = np.random.default_rng(5)
    for _ in range(100):
        areas = [_random_area(rng) for _ in range(N_NODES)]
        predicted = rng.uniform(-10, 300, (N_NODES, 2))
        radii = rng.uniform(0.2, 12, N_NODES)
        weight = float(rng.uniform(0.01, 3))
        for area, p, r, got in zip(areas, predicted, radii, prior_costs(areas, predicted, radii, weight),
                                   strict=True):
            d = area.points() - p
            want = (weight * (d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) / max(r, 1.0) ** 2).reshape(area.shape)
            assert got.shape == area.shape and np.array_equal(_bits(got), _bits(want))


def test_whole_pixel_shift_reuses_the_lerp_weights_exactly():
    """Grids and field moved together by whole pixels give the very same table, from the cached weights."""
    rng = np.random.default_rng(4)
    potential = rng.random((50, 60)).astype(np.float32)
    moved = np.ones((57, 63), np.float32)
    moved[7:, 3:] = potential
    a, b = SearchArea((20.0, 10.0), 2.0, (4, 5)), SearchArea((24.0, 30.0), 1.0, (3, 3))
    a2, b2 = SearchArea((23.0, 17.0), 2.0, (4, 5)), SearchArea((27.0, 37.0), 1.0, (3, 3))
    _clear_caches()
    ref = pair_energy_table(potential, a.xs(), a.ys(), b.xs(), b.ys(), 19, 1.0)
    held = len(stick_energy._LERP)
    got = pair_energy_table(moved, a2.xs(), a2.ys(), b2.xs(), b2.ys(), 19, 1.0)
    assert len(stick_energy._LERP) == held == 2  # one per axis, reused
    assert np.array_equal(got, ref)


def test_leader_ties_within_table_rounding_keep_the_tracked_labelling():
    """Two labellings whose summed energies differ by less than the float32 tables' rounding are a tie
    (the first keeps the lead); a real difference still decides."""
    from types import SimpleNamespace

    from tracker.stick_energy import pair_rtol
    from tracker.tracking import Tracker

    t = Tracker(np.zeros((40, 30, 3), np.uint8), 25.0)
    rtol = pair_rtol(max(max(h._constraints().samples()) for h in t.hyps))
    first = np.array([3.0, 4.0])
    # the second cheaper by a relative gap g: a tie (first leads) up to 2·rtol, the second past it
    for g, leader in ((rtol, 0), (10 * rtol, 1), (-10 * rtol, 0), (0.0, 0)):
        t.held = [[SimpleNamespace(energy=v) for v in row] for row in (first, first * (1 - g))]
        assert t._leader() == leader


def test_shared_tables_and_snapshots_track_as_separate_deep_copies(monkeypatch):
    """The frame's stick tables shared by the hypotheses, and tracker snapshots that copy only what a
    step changes in place, track exactly as per-tracker tables and full deep copies do, through the
    direction trial and a crossing's fork."""
    import copy

    from tracker.tracking import FigureTracker, Tracker

    scene = render_scene(SceneParams(n_frames=50))  # its thighs cross and part at frame 43
    forks = []
    swapped_copy = FigureTracker.swapped_copy

    def counted(self):
        forks.append(1)
        return swapped_copy(self)

    monkeypatch.setattr(FigureTracker, "swapped_copy", counted)
    fast = list(Tracker(scene.background, scene.params.fps).run(scene.frames))
    assert forks, "the scene should hold a crossing"
    step = FigureTracker.step

    def deep_snapshot(self):
        memo = {id(self.front): self.front}
        if self.last is not None:
            memo[id(self.last.front)] = self.last.front
        return copy.deepcopy(self, memo)

    monkeypatch.setattr(FigureTracker, "snapshot", deep_snapshot)
    monkeypatch.setattr(FigureTracker, "step", lambda self, frame, front=None, tables=None:
                        step(self, frame, front))
    plain = list(Tracker(scene.background, scene.params.fps).run(scene.frames))
    assert [r.status for r in fast] == [r.status for r in plain]
    for a, b in zip(fast, plain, strict=True):
        assert np.array_equal(a.nodes, b.nodes, equal_nan=True) and a.direction == b.direction
        assert a.energy == b.energy or (np.isnan(a.energy) and np.isnan(b.energy))


def _bilinear_per_corner(potential: np.ndarray, x: np.ndarray, y: np.ndarray, outside: float) -> np.ndarray:
    """Bilinear sampling read corner by corner, each corner checked against the image on its own."""
    h, w = potential.shape
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    c, r = x0.astype(np.int64), y0.astype(np.int64)

    def pixel(rows, cols):
        inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
        vals = potential[np.clip(rows, 0, h - 1), np.clip(cols, 0, w - 1)].astype(np.float64)
        return np.where(inside, vals, outside)

    top = (1.0 - fx) * pixel(r, c) + fx * pixel(r, c + 1)
    bot = (1.0 - fx) * pixel(r + 1, c) + fx * pixel(r + 1, c + 1)
    return (1.0 - fy) * top + fy * bot


@pytest.mark.parametrize("where", ["inside", "edges", "anywhere"])
def test_bilinear_one_gather_equals_per_corner_reads(where):
    """The four corners read in one gather (and without bounds checks when every sample is inside) give
    the per-corner reads' values bit for bit, inside, on the last row and column and beyond the image."""
    from tracker.stick_energy import bilinear

    rng = np.random.default_rng({"inside": 1, "edges": 2, "anywhere": 3}[where])
    potential = rng.random((40, 50)).astype(np.float32)
    for _ in range(200):
        shape = (int(rng.integers(1, 30)),) if rng.random() < 0.7 else (3, int(rng.integers(1, 9)))
        if where == "inside":  # every corner inside: the unchecked path
            x, y = rng.uniform(0, 48.999, shape), rng.uniform(0, 38.999, shape)
        elif where == "edges":  # on and around the last pixel centres and the first
            x = rng.choice([-1.0, -0.5, 0.0, 0.25, 48.0, 48.5, 49.0, 49.5, 50.0], shape)
            y = rng.choice([-1.0, -0.5, 0.0, 0.25, 38.0, 38.5, 39.0, 39.5, 40.0], shape)
        else:
            x, y = rng.uniform(-20, 70, shape), rng.uniform(-20, 60, shape)
        got, want = bilinear(potential, x, y, 0.75), _bilinear_per_corner(potential, x, y, 0.75)
        assert got.shape == want.shape and np.array_equal(_bits(got), _bits(want))


def test_leg_band_shortcuts_answer_as_sampling_and_drawing():
    """may_lie_on_leg's shortcut (a point farther from the sticks than any band radius their box allows
    is not in the band) answers as sampling the sticks does, for points near the leg and far from it;
    share_one_limb given the bands already drawn answers as drawing them."""
    from test_lost_leg import setup

    from tracker.leg_separation import HIP_CLEAR, leg_band, leg_samples, may_lie_on_leg, share_one_limb
    scene = render_scene(SceneParams(n_frames=12))
    front, true, cons, lost = setup(scene, 10)
    clear = HIP_CLEAR * float(cons.nominal[6])
    rng = np.random.default_rng(0)
    near = far = 0
    for nodes in (np.round(true), lost):
        for leg in "ab":
            for point in np.concatenate([nodes[7:] + rng.normal(0, 12, (4, 2)),
                                         rng.uniform([0, 0], front.distance.shape[::-1], (40, 2))]):
                sampled = any(np.any(np.linalg.norm(pts - point, axis=1) <= r + 2.0)
                              for pts, r in leg_samples(nodes, leg, front.distance, clear))
                assert may_lie_on_leg(point, nodes, leg, front.distance, clear) == sampled
                near, far = near + sampled, far + (not sampled)
        bands = {s: leg_band(nodes, s, front.distance, clear) for s in "ab"}
        assert share_one_limb(front.potential, nodes, cons, front.distance, 0.3, bands) == \
            share_one_limb(front.potential, nodes, cons, front.distance, 0.3)
    assert near >= 5 and far >= 40
