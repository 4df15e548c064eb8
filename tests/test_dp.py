"""The exact constrained DP against brute force, the pairwise reference, and a known figure."""

from __future__ import annotations

import numpy as np
import pytest

from tracker import stick_energy as stick_energy_module
from tracker.dp import (
    Constraints,
    SearchArea,
    descendants,
    solve,
    solve_subtrees,
    window_min,
    window_min_dense,
)
from tracker.figure import (
    N_NODES,
    N_STICKS,
    PARENT,
    PARENT_STICK,
    angles_from_nodes,
    nodes_from_angles,
    orientation,
    stick_lengths,
    wrap_deg,
)
from tracker.gait_plausibility import ShankCost
from tracker.stick_energy import bilinear, pair_energy_table, pair_rtol, stick_energies, stick_energy

FREE = np.tile([-180.0, 180.0], (N_STICKS, 1))
SMALL_LENGTHS = np.array([6.0, 9, 9, 8, 8, 18, 12, 12, 12, 12])
SMALL_ALPHA = np.array([5.0, 20, -30, 40, 60, -10, 15, -20, -25, -5])
CHILDREN = {i: [k for k in range(1, N_NODES) if PARENT[k] == i] for i in range(N_NODES)}


def smooth_potential(rng: np.random.Generator, h: int = 64, w: int = 48) -> np.ndarray:
    """A continuous random field in (0, 1): a few random Gaussian bumps and a gradient."""
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    p = 0.2 * (xx / w + yy / h)
    for _ in range(8):
        cx, cy, s = rng.uniform(0, w), rng.uniform(0, h), rng.uniform(3, 10)
        p += rng.uniform(0.2, 1.0) * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * s * s))
    return (p / p.max()).astype(np.float32)


def random_areas(rng: np.random.Generator, nodes: np.ndarray) -> list[SearchArea]:
    """Per node a 1×2 … 1×3 / 2×1 … 3×1 grid with a random step near the node (≤ 3 points)."""
    areas = []
    for x, y in nodes:
        shape = [(1, 3), (3, 1), (1, 2), (2, 1), (3, 1), (1, 3)][rng.integers(6)]
        step = rng.uniform(0.5, 1.5)
        origin = (x + rng.uniform(-1.5, 0.5), y + rng.uniform(-1.5, 0.5))
        areas.append(SearchArea(origin, step, shape))
    return areas


def small_instance(seed: int):
    rng = np.random.default_rng(seed)
    potential = smooth_potential(rng)
    nodes = nodes_from_angles(np.array([22.0, 5.0]), SMALL_ALPHA, SMALL_LENGTHS, 1)
    return potential, random_areas(rng, nodes), nodes


def stick_table(potential, a: SearchArea, b: SearchArea, n: int, outside: float, nominal=None, method="fast"):
    """Energies of every pair a → b as the DP method under test forms them: "fast" the float32-product
    pair table (the DP is exact for those tables, so brute force over them must match it to float64
    rounding), "pairwise" the scalar float64 definition."""
    if method == "fast":
        return pair_energy_table(potential, a.xs(), a.ys(), b.xs(), b.ys(), n, outside, nominal)
    return np.array([[stick_energy(potential, p, q, n, outside, nominal) for q in b.points()]
                     for p in a.points()])


def brute_force(potential, areas, constraints, method="fast"):
    """Every combination of candidates: (energy per stick (10, N), feasible per constraint, index (11, N))."""
    pts = [a.points() for a in areas]
    n = constraints.samples()
    outside = float(potential.max())
    idx = np.indices([len(p) for p in pts]).reshape(N_NODES, -1)
    energy = np.empty((N_STICKS, idx.shape[1]))
    length_ok = np.empty_like(energy, dtype=bool)
    theta = np.empty_like(energy)
    for k in range(1, N_NODES):
        u, j = PARENT[k], k - 1
        table = stick_table(potential, areas[u], areas[k], n[j], outside, method=method)
        energy[j] = table[idx[u], idx[k]]
        vec = pts[k][idx[k]] - pts[u][idx[u]]
        length = np.sqrt(vec[:, 0] ** 2 + vec[:, 1] ** 2)
        length_ok[j] = (length >= constraints.lengths[j, 0]) & (length <= constraints.lengths[j, 1])
        theta[j] = orientation(vec, constraints.direction)
    alpha = theta.copy()
    for j in range(1, N_STICKS):
        alpha[j] = theta[j] - theta[PARENT_STICK[j]]
    alpha = wrap_deg(alpha)
    angle_ok = (alpha >= constraints.angles[:, :1]) & (alpha <= constraints.angles[:, 1:])
    return energy, length_ok, angle_ok, idx


def subtree_sticks(i: int) -> set[int]:
    """Sticks of node i's table: the stick into i and every stick below i in the figure tree."""
    out = {i - 1} if i > 0 else set()
    for c in CHILDREN[i]:
        out |= subtree_sticks(c)
    return out


def brute_tables(energy, length_ok, angle_ok, idx, areas):
    tables = []
    for i in range(N_NODES):
        s = sorted(subtree_sticks(i))
        angles = [j for j in s if j == 0 or PARENT_STICK[j] in s]
        ok = length_ok[s].all(axis=0) & angle_ok[angles].all(axis=0)
        t = np.full(areas[i].size, np.inf)
        np.minimum.at(t, idx[i], np.where(ok, energy[s].sum(axis=0), np.inf))
        tables.append(t.reshape(areas[i].shape))
    return tables


def check_against_brute(potential, areas, constraints):
    """Both DP methods against a brute force over the same tables (float64 sums: rtol 1e-9)."""
    for method in ("pairwise", "fast"):
        out = check_method_against_brute(potential, areas, constraints, method)
    return out


def check_method_against_brute(potential, areas, constraints, method):
    energy, length_ok, angle_ok, idx = brute_force(potential, areas, constraints, method)
    total = np.where(length_ok.all(axis=0) & angle_ok.all(axis=0), energy.sum(axis=0), np.inf)
    best = int(np.argmin(total))
    result = solve(potential, areas, constraints, method)
    assert result.energy == pytest.approx(total[best], rel=1e-9)
    assert np.array_equal(result.index, idx[:, best])
    assert np.allclose(result.stick_energy, energy[:, best], rtol=1e-9)
    assert np.array_equal(result.nodes, np.array([areas[i].points()[idx[i, best]] for i in range(N_NODES)]))
    for got, want in zip(result.tables, brute_tables(energy, length_ok, angle_ok, idx, areas), strict=True):
        assert np.array_equal(np.isinf(got), np.isinf(want))
        assert np.allclose(got[np.isfinite(got)], want[np.isfinite(want)], rtol=1e-9)
    return length_ok, angle_ok, total


def test_stick_energy_definition():
    p = np.arange(12, dtype=np.float32).reshape(3, 4)  # P = 4y + x: bilinear is exact
    assert bilinear(p, np.array([1.25]), np.array([0.5]), 99.0)[0] == pytest.approx(3.25)
    assert bilinear(p, np.array([-1.0]), np.array([0.0]), 99.0)[0] == 99.0
    # Linear field: the midpoint rule is exact, e = length · P(midpoint).
    assert stick_energy(p, (0.5, 0.0), (2.5, 1.5), 7, 99.0) == pytest.approx(2.5 * (1.5 + 4 * 0.75))
    assert stick_energy(np.zeros((5, 5)), (-10, 0), (-10, 3), 4, 1.0) == pytest.approx(3.0)


def test_pair_table_matches_scalar_energy():
    rng = np.random.default_rng(3)
    potential = rng.random((30, 35)).astype(np.float32)
    a, b = SearchArea((-3.3, 2.2), 1.7, (3, 4)), SearchArea((25.1, 20.6), 2.5, (2, 3))
    table = pair_energy_table(potential, a.xs(), a.ys(), b.xs(), b.ys(), 23, 0.9)
    ref = np.array([[stick_energy(potential, p, q, 23, 0.9) for q in b.points()] for p in a.points()])
    # float32 products: within the bound pair_rtol derives (not float64's ~1e-15)
    assert np.allclose(table, ref, rtol=pair_rtol(23), atol=0)
    assert pair_rtol(23) < 4e-6


@pytest.mark.parametrize("block", [16384, 50])
def test_stick_energies_are_stick_energy_bit_for_bit(block, monkeypatch):
    """Many sticks at once (in blocks of samples), inside and beyond the image, with and without nominal
    lengths: the very floats of the scalar definition."""
    monkeypatch.setattr(stick_energy_module, "_BLOCK_SAMPLES", block)
    rng = np.random.default_rng(5)
    potential = rng.random((30, 35)).astype(np.float32)
    p, q = rng.uniform(-5, 40, (60, 2)), rng.uniform(-5, 40, (60, 2))
    for n, nominal in ((2, None), (9, 7.3), (23, None)):
        want = [stick_energy(potential, a, b, n, 0.9, nominal) for a, b in zip(p, q, strict=True)]
        assert np.array_equal(stick_energies(potential, p, q, n, 0.9, nominal), want)


@pytest.mark.parametrize("seed", [0, 1])
def test_unconstrained_equals_brute_force(seed):
    potential, areas, _ = small_instance(seed)
    check_against_brute(potential, areas, Constraints(np.tile([0.0, 80.0], (N_STICKS, 1)), FREE))


@pytest.mark.parametrize("seed", [2, 3, 4])
def test_length_constraints_equal_brute_force(seed):
    potential, areas, _ = small_instance(seed)
    lengths = np.stack([0.85 * SMALL_LENGTHS, 1.15 * SMALL_LENGTHS], axis=1)
    length_ok, _, total = check_against_brute(potential, areas, Constraints(lengths, FREE))
    assert not length_ok.all() and np.isfinite(total).any()


@pytest.mark.parametrize("seed", [0, 2, 4, 10])
def test_angle_constraints_equal_brute_force(seed):
    potential, areas, _ = small_instance(seed)
    lengths = np.tile([0.0, 40.0], (N_STICKS, 1))
    # A window around the true angles that every candidate set straddles at some stick.
    angles = np.stack([SMALL_ALPHA - 12, SMALL_ALPHA + 12], axis=1)
    _, angle_ok, total = check_against_brute(potential, areas, Constraints(lengths, angles))
    cut = ~angle_ok.all(axis=1)
    assert cut[1:].sum() >= 4, "the angle ranges should cut combinations at most joints"
    assert np.isfinite(total).any() and not np.isfinite(total).all()


def test_length_and_angle_constraints_equal_brute_force():
    potential, areas, _ = small_instance(3)
    lengths = np.stack([0.8 * SMALL_LENGTHS, 1.2 * SMALL_LENGTHS], axis=1)
    angles = np.stack([SMALL_ALPHA - 15, SMALL_ALPHA + 15], axis=1)
    _, _, total = check_against_brute(potential, areas, Constraints(lengths, angles))
    assert np.isfinite(total).any() and not np.isfinite(total).all()


def test_infeasible_everywhere():
    potential, areas, _ = small_instance(7)
    angles = FREE.copy()
    angles[8] = [170.0, 175.0]  # no knee bends this way
    result = solve(potential, areas, Constraints(np.tile([0.0, 40.0], (N_STICKS, 1)), angles))
    assert result.energy == np.inf and np.isnan(result.nodes).all()
    assert np.isinf(result.tables[0]).all()


def window_cases():
    rng = np.random.default_rng(11)
    grid = np.stack(np.meshgrid(np.arange(-4, 5.0), np.arange(-4, 5.0)), -1).reshape(-1, 2)
    for lo, hi in [(-45, 45), (-70, 90), (-10, 150), (-150, 5), (-180, 90), (90, 180), (30, 20)]:
        # Integer offsets: many angles exactly on a window end (45°, 90° between grid vectors).
        theta = orientation(grid[None, :, :] + [[[0.0, 20.0]]] - grid[:, None, :], 1)
        query = orientation(grid[None, :, :] + [[[3.0, 30.0]]] - grid[:, None, :], 1)
        values = rng.random(theta.shape)
        yield values, theta, query, lo, hi
        yield values, theta + 90.0 * rng.integers(-1, 2, theta.shape), wrap_deg(query + 135.0), lo, hi


def test_window_min_rmq_equals_dense():
    for values, theta, query, lo, hi in window_cases():
        theta = wrap_deg(theta)
        fast = window_min(values, theta, query, lo, hi)
        assert np.array_equal(fast, window_min_dense(values, theta, query, lo, hi))


def walking_figure():
    lengths = np.array([17.0, 28, 28, 22, 22, 44, 37, 37, 37, 37])
    alpha = np.array([5.0, 25, -20, 40, 30, -8, 25, -15, -30, -5])
    return nodes_from_angles(np.array([120.0, 30.0]), alpha, lengths, 1), lengths


def realistic_constraints(lengths):
    angles = np.array(
        [[-40, 40], [-70, 90], [-70, 90], [-10, 150], [-10, 150], [-45, 45], [-40, 100], [-40, 100],
         [-150, 5], [-150, 5]], dtype=float,
    )
    return Constraints(np.stack([0.85 * lengths, 1.15 * lengths], axis=1), angles)


def valley_potential(nodes, shape=(256, 240), sigma=4.0):
    """P = 1 − exp(−d²/2σ²), d the distance to the figure's sticks: 0 exactly on the sticks."""
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]].astype(float)
    d2 = np.full(shape, np.inf)
    for k in range(1, N_NODES):
        p, q = nodes[PARENT[k]], nodes[k]
        v = q - p
        t = np.clip(((xx - p[0]) * v[0] + (yy - p[1]) * v[1]) / (v @ v), 0, 1)
        d2 = np.minimum(d2, (xx - p[0] - t * v[0]) ** 2 + (yy - p[1] - t * v[1]) ** 2)
    return (1.0 - np.exp(-d2 / (2 * sigma * sigma))).astype(np.float32)


def test_valley_figure_found_exactly():
    # Axis-aligned sticks between pixel centres: bilinear samples along them read only the valley's zero
    # pixels, so the true figure has energy exactly 0 and every other candidate figure more.
    alpha = np.array([0.0, 90, 0, 0, 90, 0, 0, 90, 0, -90])  # α1 = 90 sits on the shoulder range's end
    nodes = np.round(nodes_from_angles(np.array([120.0, 30.0]), alpha, walking_figure()[1], 1))
    potential = valley_potential(nodes)
    rng = np.random.default_rng(5)
    radius = [1] + [3] * (N_NODES - 1)
    areas = [SearchArea.around(c + rng.integers(-r, r + 1, 2), r) for c, r in zip(nodes, radius, strict=True)]
    true = stick_lengths(nodes)
    # Zero all along a valley stick, a leaf could slide inward for free: pin the lengths from below.
    cons = Constraints(np.stack([true - 0.5, 1.15 * true], axis=1), realistic_constraints(true).angles)
    result = solve(potential, areas, cons)
    assert np.array_equal(result.nodes, nodes)
    assert result.energy == 0.0


def test_slanted_valley_figure_found_within_a_pixel():
    nodes, lengths = walking_figure()
    potential = valley_potential(nodes)
    areas = [SearchArea.around(c, 1 if i == 0 else 4) for i, c in enumerate(nodes)]
    angles = realistic_constraints(lengths).angles
    cons = Constraints(np.stack([lengths - 0.5, 1.15 * lengths], axis=1), angles)
    result = solve(potential, areas, cons)
    assert np.abs(result.nodes - nodes).max() <= 1.5


def test_fast_equals_pairwise_realistic():
    nodes, lengths = walking_figure()
    rng = np.random.default_rng(9)
    potential = valley_potential(nodes + rng.normal(0, 1.5, nodes.shape), sigma=5.0)
    potential += rng.uniform(0, 0.02, potential.shape).astype(np.float32)
    areas = [SearchArea.around(c + rng.normal(0, 1.5, 2), 1 if i == 0 else 2) for i, c in enumerate(nodes)]
    cons = realistic_constraints(lengths)
    fast, ref = solve(potential, areas, cons), solve(potential, areas, cons, method="pairwise")
    assert np.isfinite(fast.energy)
    assert np.array_equal(fast.nodes, ref.nodes)
    # fast's stick tables are float32 products (pair_rtol of the most samples bounds each, so their sums)
    rtol = pair_rtol(max(cons.samples()))
    assert fast.energy == pytest.approx(ref.energy, rel=rtol)
    for a, b in zip(fast.tables, ref.tables, strict=True):
        assert np.array_equal(np.isinf(a), np.isinf(b))
        assert np.allclose(a[np.isfinite(a)], b[np.isfinite(b)], rtol=rtol, atol=0)
    alpha = angles_from_nodes(fast.nodes, 1)
    assert ((alpha >= cons.angles[:, 0]) & (alpha <= cons.angles[:, 1])).all()
    length = stick_lengths(fast.nodes)
    assert ((length >= cons.lengths[:, 0]) & (length <= cons.lengths[:, 1])).all()


def test_tables_are_consistent():
    nodes, lengths = walking_figure()
    potential = valley_potential(nodes, sigma=5.0)
    areas = [SearchArea.around(c, 1 if i == 0 else 2) for i, c in enumerate(nodes)]
    result = solve(potential, areas, realistic_constraints(lengths))
    assert result.tables[0].min() == result.energy
    assert result.tables[0].reshape(-1)[result.index[0]] == result.energy
    # Node 1's table covers every stick: it is the best total with the neck base at each position.
    assert result.tables[1].min() == pytest.approx(result.energy, rel=1e-12)
    for i in range(1, N_NODES):
        own = sum(result.stick_energy[j] for j in subtree_sticks(i))
        assert result.tables[i].reshape(-1)[result.index[i]] <= own * (1 + 1e-12)
        assert result.tables[i].shape == areas[i].shape


def nominal_brute_force(potential, areas, cons, unary, lengths, method, stick_costs=None):
    """Total energy + priors (+ stick_costs: node → cost of its stick's orientation) of every combination
    (inf where a length is out of range), and the index."""
    pts = [a.points() for a in areas]
    n, outside = cons.samples(), float(potential.max())
    idx = np.indices([len(p) for p in pts]).reshape(N_NODES, -1)
    total = np.zeros(idx.shape[1])
    feasible = np.ones(idx.shape[1], bool)
    for k in range(1, N_NODES):
        u, j = PARENT[k], k - 1
        table = stick_table(potential, areas[u], areas[k], n[j], outside, lengths[j], method)
        total += table[idx[u], idx[k]]
        vec = pts[k][idx[k]] - pts[u][idx[u]]
        length = np.hypot(vec[:, 0], vec[:, 1])
        feasible &= (length >= cons.lengths[j, 0]) & (length <= cons.lengths[j, 1])
        if stick_costs and k in stick_costs:
            total += stick_costs[k](orientation(vec, 1))
    for i, cost in enumerate(unary):
        if cost is not None:
            total += cost.ravel()[idx[i]]
    return np.where(feasible, total, np.inf), idx


@pytest.mark.parametrize("seed", [5, 6])
def test_nominal_lengths_and_unary_priors_equal_brute_force(seed):
    """Length-neutral energies (h_j × mean P) plus per-node prior costs: still the exact optimum."""
    potential, areas, nodes = small_instance(seed)
    rng = np.random.default_rng(seed)
    lengths = stick_lengths(nodes)
    cons = Constraints(np.stack([lengths * 0.8, lengths * 1.25], 1), FREE, 1, 1.0, nominal=lengths)
    unary = [rng.uniform(0, 2.0, a.shape) for a in areas]
    unary[3] = None
    for method in ("fast", "pairwise"):  # each against a brute force over its own tables
        total, idx = nominal_brute_force(potential, areas, cons, unary, lengths, method)
        best = int(np.argmin(total))
        result = solve(potential, areas, cons, method=method, unary=unary)
        assert result.energy == pytest.approx(total[best], rel=1e-9)
        assert np.array_equal(result.index, idx[:, best])
    # The priors change the answer on these instances, so they are really in the sum.
    assert not np.array_equal(solve(potential, areas, cons).index, result.index)


@pytest.mark.parametrize("seed", [2, 5])
def test_descendants_are_the_best_completion(seed):
    """Knees moved to any other candidates: the ankles descendants() picks are the brute-force best ones
    given the knees and the rest of the solve's figure (lengths and angles constrained)."""
    potential, areas, _ = small_instance(seed)
    lengths = np.stack([0.8 * SMALL_LENGTHS, 1.2 * SMALL_LENGTHS], axis=1)
    cons = Constraints(lengths, np.stack([SMALL_ALPHA - 15, SMALL_ALPHA + 15], axis=1))
    result = solve(potential, areas, cons)
    energy, length_ok, angle_ok, idx = brute_force(potential, areas, cons)
    total = np.where(length_ok.all(axis=0) & angle_ok.all(axis=0), energy.sum(axis=0), np.inf)
    rest = np.all(idx[:7] == result.index[:7, None], axis=0)
    checked = 0
    for i in range(areas[7].size):
        for j in range(areas[8].size):
            mine = rest & (idx[7] == i) & (idx[8] == j)
            if not np.isfinite(total[mine]).any():
                continue
            best = idx[:, mine][:, int(np.argmin(total[mine]))]
            nodes = descendants(result, areas, {7: i, 8: j})
            want = np.array([a.points()[k] for a, k in zip(areas, best, strict=True)])
            assert np.array_equal(nodes, want)
            checked += 1
    assert checked >= 2


def _legs_instance(seed: int, upper_from: str):
    """Legs of 2–3 × 2–3 candidates below one hip; every other node one point: the solve's own figure
    (feasible) or a node moved off it ("moved": lengths or angles may then be out of range)."""
    potential, areas, nodes = small_instance(seed)
    rng = np.random.default_rng(seed)
    lengths = np.stack([0.75 * SMALL_LENGTHS, 1.3 * SMALL_LENGTHS], axis=1)
    cons = Constraints(lengths, np.stack([SMALL_ALPHA - 25, SMALL_ALPHA + 25], axis=1), 1, 1.0, SMALL_LENGTHS)
    fit = solve(potential, areas, cons).nodes
    fixed = fit.copy() if np.isfinite(fit).all() else nodes.copy()
    if upper_from == "moved":
        fixed[int(rng.integers(0, 7))] += rng.uniform(-4, 4, 2)
    out = [SearchArea(tuple(fixed[k]), 1.0, (1, 1)) for k in range(7)]
    for k in range(7, N_NODES):
        shape = (int(rng.integers(2, 4)), int(rng.integers(2, 4)))
        out.append(SearchArea((nodes[k, 0] - 1.0, nodes[k, 1] - 1.0), float(rng.uniform(0.7, 1.3)), shape))
    unary = [None] * 7 + [rng.uniform(0, 0.5, a.shape) for a in out[7:]]
    return potential, out, cons, unary


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
@pytest.mark.parametrize("upper_from", ["fit", "moved"])
def test_solve_subtrees_equals_solve_below_a_fixed_hip(seed, upper_from):
    """The legs below a hip whose figure above is fixed: solve_subtrees gives solve's legs, tables and
    descendants, and is infeasible exactly when solve is (fixed sticks out of range included)."""
    potential, areas, cons, unary = _legs_instance(seed, upper_from)
    costs = {9: lambda t: 0.01 * np.abs(t), 10: lambda t: 0.02 * t * t / 180.0}
    # costs that add themselves in place (the shanks' orientation cost), and a stick cache both share
    shank = {k: ShankCost(float(SMALL_LENGTHS[k - 1])) for k in (9, 10)}
    for stick_costs, cache in ((None, None), (costs, None), (shank, {})):
        full = solve(potential, areas, cons, unary=unary, stick_costs=stick_costs, stick_cache=cache)
        legs = solve_subtrees(potential, areas, cons, 6, unary=unary, stick_costs=stick_costs,
                              stick_cache=cache)
        if cache is not None:  # the tables solve left in the cache: the same legs as without it
            alone = solve_subtrees(potential, areas, cons, 6, unary=unary, stick_costs=stick_costs)
            assert np.array_equal(legs.nodes, alone.nodes, equal_nan=True) and legs.energy == alone.energy
        assert np.isfinite(full.energy) == np.isfinite(legs.energy)
        for k in range(7, N_NODES):
            assert np.array_equal(full.tables[k], legs.tables[k])
        if not np.isfinite(full.energy):
            continue
        assert np.array_equal(full.index[7:], legs.index[7:])
        assert np.array_equal(full.nodes, legs.nodes)
        assert np.array_equal(full.stick_energy[6:], legs.stick_energy[6:])
        assert legs.energy <= full.energy
        for i in range(areas[7].size):
            for j in range(areas[8].size):
                assert np.array_equal(descendants(full, areas, {7: i, 8: j}),
                                      descendants(legs, areas, {7: i, 8: j}))


def test_solve_subtrees_needs_single_points_above():
    potential, areas, cons, unary = _legs_instance(1, "fit")
    wide = list(areas)
    wide[3] = SearchArea(areas[3].origin, 1.0, (2, 1))
    with pytest.raises(ValueError, match="single candidate"):
        solve_subtrees(potential, wide, cons, 6)
    with pytest.raises(ValueError, match="below root"):
        solve_subtrees(potential, areas, cons, 6, unary=[np.zeros((1, 1))] + [None] * 10)


@pytest.mark.parametrize("seed", [1, 2])
def test_sparse_equals_pairwise(seed):
    """method "sparse" (the definition on the pairs a figure can use only) finds pairwise's figure, energy
    and stick energies: with every node searched, and in a wider search of the legs below a fixed hip
    (where it leaves out the knees the thigh cannot reach and the ankles the knee angle forbids)."""
    potential, every, _ = small_instance(seed)
    every_cons = Constraints(np.stack([0.8 * SMALL_LENGTHS, 1.2 * SMALL_LENGTHS], axis=1),
                             np.stack([SMALL_ALPHA - 15, SMALL_ALPHA + 15], axis=1))
    _, legs, legs_cons, _ = _legs_instance(seed, "fit")
    wide = legs[:7] + [SearchArea((a.origin[0] - 3.0, a.origin[1] - 3.0), 1.0, (7, 7)) for a in legs[7:]]
    field = {k: np.minimum(1.0, potential + 0.3).astype(np.float32) for k in (9, 10)}  # the shanks' own
    searched, pruned = 0, False
    for areas, cons, fields in ((every, every_cons, None), (wide, legs_cons, None), (wide, legs_cons, field)):
        ref = solve(potential, areas, cons, method="pairwise", stick_potentials=fields)
        got = solve(potential, areas, cons, method="sparse", stick_potentials=fields)
        assert got.energy == ref.energy
        if not np.isfinite(ref.energy):
            continue
        searched += 1
        assert np.array_equal(got.nodes, ref.nodes) and np.array_equal(got.index, ref.index)
        assert np.array_equal(got.stick_energy, ref.stick_energy)
        for a, b in zip(got.tables, ref.tables, strict=True):  # minima over the pairs it kept: never lower
            assert np.all(a >= b)
            pruned |= bool(np.any(a > b)) and areas is wide
    assert searched >= 2 and pruned
