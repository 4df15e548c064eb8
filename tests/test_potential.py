"""Potential fields Eq. 3.3 / 3.4 against brute-force minima over all skeleton points."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracker.potential import potential_gaussian, potential_squared, sigma_field
from tracker.skeleton import quasi_euclidean_distance, skeleton


def brute_fields(skel: np.ndarray, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Eq. 3.4, Eq. 3.3) by a dense min over every skeleton point, in float64."""
    h, w = skel.shape
    yy, xx = np.mgrid[:h, :w]
    ky, kx = np.nonzero(skel)
    d2 = (yy[..., None] - ky) ** 2 + (xx[..., None] - kx) ** 2
    sk = sigma[ky, kx].astype(np.float64)
    gauss = (1.0 - np.exp(-d2 / (2.0 * sk * sk))).min(axis=-1)
    return gauss, d2.min(axis=-1).astype(np.float64)


def random_case(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(5, 40)), int(rng.integers(5, 40))
    skel = rng.random((h, w)) < rng.uniform(0.005, 0.08)
    skel[rng.integers(h), rng.integers(w)] = True
    sigma = np.where(skel, rng.uniform(0.3, 6.0, (h, w)), 0.0).astype(np.float32)
    return skel, sigma


@pytest.mark.parametrize("seed", range(40))
def test_fields_match_brute_force(seed: int) -> None:
    skel, sigma = random_case(seed)
    gauss_ref, sq_ref = brute_fields(skel, sigma)
    gauss = potential_gaussian(skel, sigma)
    sq = potential_squared(skel)
    assert gauss.dtype == np.float32 and sq.dtype == np.float32
    assert np.abs(gauss - gauss_ref).max() <= 1e-5
    assert np.abs(sq - sq_ref).max() <= 1e-5
    assert gauss.min() >= 0 and gauss.max() <= 1
    assert np.all(gauss[skel] == 0) and np.all(sq[skel] == 0)


@pytest.mark.parametrize("tol", [1e-3, 1e-6, 1e-9])
def test_gaussian_error_within_tolerance(tol: float) -> None:
    skel, sigma = random_case(99)
    gauss_ref, _ = brute_fields(skel, sigma)
    assert np.abs(potential_gaussian(skel, sigma, tol) - gauss_ref).max() <= tol + 1e-7


def test_silhouette_pipeline_matches_brute_force() -> None:
    yy, xx = np.mgrid[:60, :50]
    mask = ((yy - 20) ** 2 + (xx - 25) ** 2 <= 81) | ((np.abs(xx - 25) <= 5) & (yy > 20) & (yy < 55))
    dist = quasi_euclidean_distance(mask)
    skel = skeleton(dist, 0.5)
    sigma = sigma_field(skel, dist)
    np.testing.assert_allclose(sigma[skel], dist[skel] / 3, rtol=1e-6)
    assert np.all(sigma[~skel] == 0)
    gauss_ref, sq_ref = brute_fields(skel, sigma)
    assert np.abs(potential_gaussian(skel, sigma) - gauss_ref).max() <= 1e-5
    assert np.array_equal(potential_squared(skel), sq_ref.astype(np.float32))


def test_squared_is_exact_on_a_larger_image() -> None:
    rng = np.random.default_rng(7)
    skel = rng.random((120, 130)) < 0.002
    _, sq_ref = brute_fields(skel, skel.astype(np.float32))
    assert np.array_equal(potential_squared(skel), sq_ref.astype(np.float32))


def test_empty_skeleton() -> None:
    skel = np.zeros((7, 9), bool)
    assert np.all(potential_gaussian(skel, np.zeros((7, 9), np.float32)) == 1)
    assert np.all(potential_squared(skel) == 7 * 7 + 9 * 9)


def test_single_point_gives_the_gaussian_profile() -> None:
    skel = np.zeros((41, 45), bool)
    skel[20, 17] = True
    s = 2.5
    sigma = np.where(skel, s, 0).astype(np.float32)
    yy, xx = np.mgrid[:41, :45]
    r2 = (yy - 20) ** 2 + (xx - 17) ** 2
    expected = 1 - np.exp(-r2 / (2 * s * s))
    tol = 1e-6
    got = potential_gaussian(skel, sigma, tol)
    assert np.abs(got - expected).max() <= tol + 1e-7
    # Inside the radius of influence the profile is the Gaussian itself, outside it is exactly 1.
    inside = r2 <= 2 * math.log(1 / tol) * s * s
    np.testing.assert_allclose(got[inside], expected[inside], atol=1e-7)
    assert np.all(got[~inside] == 1)
    assert got[20, 17] == 0 and np.isclose(got[20, 17 + 2], 1 - math.exp(-4 / 12.5), atol=1e-7)


def test_sigma_field_is_a_third_of_the_distance_on_the_skeleton_bit_for_bit() -> None:
    rng = np.random.default_rng(5)
    dist = (rng.random((40, 50)) * 30).astype(np.float32)
    skel = rng.random((40, 50)) < 0.1
    sigma = sigma_field(skel, dist)
    assert sigma.dtype == np.float32
    assert np.array_equal(sigma, np.where(skel, dist / np.float32(3.0), np.float32(0.0)))
