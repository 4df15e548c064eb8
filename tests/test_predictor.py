"""Tests of the adaptive angle predictor (paper section 5)."""

from __future__ import annotations

import numpy as np
import pytest

from tracker.predictor import AnglePredictor, make_predictor


def gait_angles(n: int, n_angles: int = 10, noise: float = 0.5, seed: int = 0) -> np.ndarray:
    """(n, n_angles) gait-like angles: 3 harmonics, period ~34 frames, amplitude ~30°, offsets, noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None]
    period = rng.uniform(31.0, 37.0, n_angles)
    w = 2 * np.pi / period
    ph = rng.uniform(0, 2 * np.pi, (3, n_angles))
    offset = rng.uniform(-40.0, 40.0, n_angles)
    amp = rng.uniform(20.0, 35.0, n_angles)
    harmonics = np.sin(w * t + ph[0]) + 0.27 * np.sin(2 * w * t + ph[1]) + 0.1 * np.sin(3 * w * t + ph[2])
    s = offset + amp * harmonics
    return s + noise * rng.standard_normal(s.shape)


def prediction_errors(pred: AnglePredictor, alpha: np.ndarray) -> np.ndarray:
    """(n − 1, n_angles) errors of the one-step predictions, wrapped to (−180, 180]."""
    err = []
    for n in range(len(alpha) - 1):
        pred.update(alpha[n])
        err.append(pred.predict() - alpha[n + 1])
    return (np.asarray(err) + 180.0) % 360.0 - 180.0


def test_initial_coefficients_extrapolate_a_ramp_exactly() -> None:
    slopes = np.linspace(-3.0, 3.0, 10)
    ramp = 10.0 + np.arange(40)[:, None] * slopes
    pred = make_predictor("adaptive")
    err = prediction_errors(pred, ramp)
    assert np.all(np.abs(err[1:]) < 1e-12)
    np.testing.assert_array_equal(pred.coefficients, np.tile([2.0, -1.0], (10, 1)))


def test_ramp_across_the_branch_cut() -> None:
    ramp = 170.0 + 1.5 * np.arange(30)  # passes +180° → −180°
    wrapped = (ramp + 180.0) % 360.0 - 180.0
    pred = AnglePredictor(n_angles=1)
    err = prediction_errors(pred, wrapped[:, None])
    assert np.all(np.abs(err[1:]) < 1e-9)
    np.testing.assert_array_equal(pred.coefficients, [[2.0, -1.0]])
    assert np.all(pred.predict() <= 180.0) and np.all(pred.predict() > -180.0)


def test_holds_last_value_until_ready() -> None:
    pred = AnglePredictor(n_angles=3)
    assert not pred.ready
    with pytest.raises(RuntimeError):
        pred.predict()
    pred.update(np.array([1.0, 2.0, 3.0]))
    assert not pred.ready
    np.testing.assert_allclose(pred.predict(), [1.0, 2.0, 3.0])
    pred.update(np.array([2.0, 2.0, 2.0]))
    assert pred.ready
    np.testing.assert_allclose(pred.predict(), [3.0, 2.0, 1.0])


def test_adaptive_beats_fixed_on_gait_like_angles() -> None:
    alpha = gait_angles(1500)
    warm = 200
    rms = {}
    for kind in ("adaptive", "fixed", "none"):
        err = prediction_errors(make_predictor(kind), alpha)[warm:]
        rms[kind] = float(np.sqrt(np.mean(err**2)))
    print(f"one-step RMS error after {warm} frames: {rms}")
    assert rms["adaptive"] < 0.95 * rms["fixed"]
    assert rms["fixed"] < rms["none"]


def test_learns_a_pure_sinusoid() -> None:
    # x[n+1] = 2cos(ω) x[n] − x[n−1] exactly, so the error can go to ~0 while (2, −1) leaves ~0.7°.
    w = 2 * np.pi / 34
    alpha = 30.0 * np.sin(w * np.arange(3000))[:, None]
    adaptive = prediction_errors(AnglePredictor(n_angles=1, quant=0.0), alpha)[-500:]
    fixed = prediction_errors(make_predictor("fixed", n_angles=1), alpha)[-500:]
    assert np.sqrt(np.mean(fixed**2)) > 0.7
    assert np.sqrt(np.mean(adaptive**2)) < 0.05


@pytest.mark.parametrize("mu", [0.1, 1.0, 1.9])
def test_long_run_stays_bounded(mu: float) -> None:
    alpha = gait_angles(5000, noise=2.0, seed=3) * 2.0  # swings up to ~±100°
    alpha[::97] += 50.0  # occasional gross mis-fits
    pred = make_predictor("adaptive", mu=mu)
    err = prediction_errors(pred, alpha)
    assert np.all(np.isfinite(err))
    assert np.all(np.abs(pred.coefficients) < 5.0)
    assert np.sqrt(np.mean(err[-1000:] ** 2)) < 40.0


def test_none_predictor_returns_last_value() -> None:
    alpha = gait_angles(50)
    pred = make_predictor("none")
    for a in alpha:
        pred.update(a)
        np.testing.assert_allclose(pred.predict(), a)


def test_fixed_predictor_never_adapts() -> None:
    pred = make_predictor("fixed")
    prediction_errors(pred, gait_angles(300))
    np.testing.assert_array_equal(pred.coefficients, np.tile([2.0, -1.0], (10, 1)))


def test_invalid_angles_do_not_adapt() -> None:
    alpha = gait_angles(300, n_angles=2)
    pred = AnglePredictor(n_angles=2)
    for a in alpha:
        pred.update(a, valid_mask=np.array([True, False]))
    assert not np.allclose(pred.coefficients[0], [2.0, -1.0])
    np.testing.assert_array_equal(pred.coefficients[1], [2.0, -1.0])


def test_nan_angle_coasts_on_the_prediction() -> None:
    pred = AnglePredictor(n_angles=2)
    pred.update(np.array([0.0, 0.0]))
    pred.update(np.array([1.0, 2.0]))
    pred.update(np.array([np.nan, 4.0]))
    np.testing.assert_allclose(pred.predict(), [3.0, 6.0])


def test_reset_restores_initial_state() -> None:
    pred = make_predictor("adaptive")
    prediction_errors(pred, gait_angles(200))
    pred.reset()
    assert not pred.ready
    np.testing.assert_array_equal(pred.coefficients, np.tile([2.0, -1.0], (10, 1)))


def test_unknown_kind_is_rejected() -> None:
    with pytest.raises(ValueError):
        make_predictor("kalman")


def test_copy_evolves_as_a_deep_copy_and_apart_from_the_original() -> None:
    import copy

    alpha = gait_angles(120, seed=4)
    pred = make_predictor("adaptive")
    for a in alpha[:60]:
        pred.update(a)
    mine, deep = pred.copy(), copy.deepcopy(pred)
    before = pred.predict()
    for a in alpha[60:]:
        mine.update(a[::-1])  # another history than the original's
        deep.update(a[::-1])
        np.testing.assert_array_equal(mine.predict(), deep.predict())
    np.testing.assert_array_equal(mine.coefficients, deep.coefficients)
    np.testing.assert_array_equal(pred.predict(), before)  # the original did not move
    assert not np.array_equal(mine.predict(), before)
