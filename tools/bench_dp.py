"""Time the DP (pairwise reference vs fast) on one core on the default walking-figure case, and fast vs
sparse on a wide search of one leg below the figure's fixed hip (the lost-leg search).

Usage: python tools/bench_dp.py [--repeat N]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tracker.dp import Constraints, SearchArea, solve  # noqa: E402
from tracker.figure import N_NODES, PARENT, nodes_from_angles  # noqa: E402
from tracker.leg_separation import reach_areas, reach_step  # noqa: E402
from tracker.stick_energy import pair_rtol  # noqa: E402

LENGTHS = np.array([17.0, 28, 28, 22, 22, 44, 37, 37, 37, 37])
ALPHA = np.array([5.0, 25, -20, 40, 30, -8, 25, -15, -30, -5])
ANGLES = np.array(
    [[-40, 40], [-70, 90], [-70, 90], [-10, 150], [-10, 150], [-45, 45], [-40, 100], [-40, 100],
     [-150, 5], [-150, 5]], dtype=float,
)
WIDTH = np.array([4.0, 3, 3, 2.5, 2.5, 7, 4.5, 4.5, 3.5, 3.5])  # σ of each body part's valley, px


def default_case(shape=(256, 240)):
    """A Gaussian-type field 1 − exp(−d²/2σ²) around a walking figure, areas and constraints."""
    nodes = nodes_from_angles(np.array([120.0, 30.0]), ALPHA, LENGTHS, 1)
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]].astype(float)
    potential = np.ones(shape)
    for k in range(1, N_NODES):
        p, v = nodes[PARENT[k]], nodes[k] - nodes[PARENT[k]]
        t = np.clip(((xx - p[0]) * v[0] + (yy - p[1]) * v[1]) / (v @ v), 0, 1)
        d2 = (xx - p[0] - t * v[0]) ** 2 + (yy - p[1] - t * v[1]) ** 2
        potential = np.minimum(potential, 1.0 - np.exp(-d2 / (2 * WIDTH[k - 1] ** 2)))
    areas = [SearchArea.around(c, 1 if i == 0 else 4) for i, c in enumerate(nodes)]
    constraints = Constraints(np.stack([0.85 * LENGTHS, 1.15 * LENGTHS], axis=1), ANGLES)
    return potential.astype(np.float32), areas, constraints


def wide_leg_areas(potential: np.ndarray, areas: list[SearchArea], constraints: Constraints,
                   height: float = 150.0) -> tuple[list[SearchArea], float]:
    """The case's figure held at its best fit, leg b's knee and ankle searched anywhere in reach of the hip
    instead (leg_separation.reach_areas, on its grid of reach_step px)."""
    fit = solve(potential, areas, constraints).nodes
    wide = [SearchArea.around(p, 0, 1.0) for p in fit]
    wide[8], wide[10] = reach_areas(fit[6], LENGTHS, "b", height)
    return wide, reach_step(height)


def time_solve(potential, areas, constraints, method: str, repeat: int):
    result = solve(potential, areas, constraints, method)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        solve(potential, areas, constraints, method)
        best = min(best, time.perf_counter() - t0)
    return result, best * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=50, help="fast solves to time (best of)")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    potential, areas, constraints = default_case()
    ref, ref_ms = time_solve(potential, areas, constraints, "pairwise", 1)
    fast, fast_ms = time_solve(potential, areas, constraints, "fast", args.repeat)
    # fast's stick tables are float32 products: energies agree to the bound stick_energy.pair_rtol derives
    rtol = pair_rtol(max(constraints.samples()))
    same = np.array_equal(ref.nodes, fast.nodes) and abs(ref.energy - fast.energy) <= rtol * abs(ref.energy)
    print(f"areas: {areas[0].shape} head, {areas[1].shape} others; energy {fast.energy:.6f}")
    print(f"pairwise {ref_ms:9.1f} ms")
    print(f"fast     {fast_ms:9.2f} ms")
    print(f"ratio    {ref_ms / fast_ms:9.0f}x")
    gap = abs(ref.energy - fast.energy)
    print(f"agree    {same} (|Δenergy| = {gap:.2e}, float32 bound {rtol * abs(ref.energy):.2e})")
    wide, step = wide_leg_areas(potential, areas, constraints)
    fast_w, fast_w_ms = time_solve(potential, wide, constraints, "fast", max(1, args.repeat // 5))
    sparse_w, sparse_w_ms = time_solve(potential, wide, constraints, "sparse", max(1, args.repeat // 5))
    same_w = np.array_equal(fast_w.nodes, sparse_w.nodes) and \
        abs(fast_w.energy - sparse_w.energy) <= rtol * abs(sparse_w.energy)
    print(f"wide leg search (knee {wide[8].shape}, ankle {wide[10].shape} at {step:.0f} px): fast "
          f"{fast_w_ms:.1f} ms, sparse {sparse_w_ms:.1f} ms, ratio {fast_w_ms / sparse_w_ms:.1f}x, "
          f"same figure: {same_w}")
    if not (same and same_w):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
