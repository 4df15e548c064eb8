"""The zero-lag Butterworth low-pass and the gap handling, against answers known without scipy."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("scipy")

from analysis.gaps import bridgeable, fill, max_gap_frames, runs  # noqa: E402
from analysis.lowpass import design, filtfilt_segments  # noqa: E402

FPS, CUTOFF, ORDER = 30.0, 6.0, 4


def amplitude(f_hz: float, n: int = 600) -> tuple[float, float]:
    """Steady-state amplitude ratio and phase (rad) of a unit sine through the filter (edges left out)."""
    t = np.arange(n) / FPS
    y = filtfilt_segments(np.sin(2 * np.pi * f_hz * t), design(FPS, CUTOFF, ORDER))
    mid = slice(n // 4, 3 * n // 4)
    # least-squares amplitude of the sine in the middle (phase free: sin and cos components)
    basis = np.stack([np.sin(2 * np.pi * f_hz * t[mid]), np.cos(2 * np.pi * f_hz * t[mid])], 1)
    coef, *_ = np.linalg.lstsq(basis, y[mid], rcond=None)
    return float(np.hypot(*coef)), float(np.arctan2(coef[1], coef[0]))


def butterworth_squared(f_hz: float) -> float:
    """|H(f)|² of a digital Butterworth (bilinear transform pre-warped at the cut-off): forward-backward."""
    w = np.tan(np.pi * f_hz / FPS) / np.tan(np.pi * CUTOFF / FPS)
    return 1.0 / (1.0 + w ** (2 * ORDER))


def test_sine_below_cutoff_passes_within_one_percent_without_lag():
    gain, phase = amplitude(1.0)
    assert abs(gain - 1) < 0.01
    assert abs(phase) < 1e-3  # zero lag


@pytest.mark.parametrize("f_hz", [6.0, 8.0, 10.0])
def test_sine_above_cutoff_is_attenuated_by_the_4th_order_formula(f_hz):
    gain, phase = amplitude(f_hz)
    assert gain == pytest.approx(butterworth_squared(f_hz), rel=0.02, abs=1e-4)
    assert abs(phase) < 1e-2
    if f_hz == CUTOFF:
        assert gain == pytest.approx(0.5, abs=0.01)  # −6 dB at the cut-off


def test_no_filter_at_or_above_nyquist():
    assert design(FPS, 15.0, ORDER) is None
    x = np.random.default_rng(0).normal(size=50)
    np.testing.assert_array_equal(filtfilt_segments(x, None), x)


def test_each_finite_stretch_is_filtered_on_its_own_short_ones_too():
    sos = design(FPS, CUTOFF, ORDER)
    x = np.full(40, 7.0)
    x[10:13] = np.nan
    x[30] = np.nan
    x[20:25] = 100.0  # a step inside the second stretch must not leak into the first
    y = filtfilt_segments(x, sos)
    np.testing.assert_array_equal(np.isnan(y), np.isnan(x))
    np.testing.assert_allclose(y[:10], 7.0, atol=1e-9)  # a constant passes unchanged
    np.testing.assert_allclose(y[31:], 7.0, atol=1e-9)  # 9 samples: shorter than scipy's default padlen
    assert runs(np.isfinite(x)) == [(0, 10), (13, 30), (31, 40)]


def test_short_gaps_are_interpolated_linearly_long_and_edge_gaps_stay_empty():
    n = 30
    ramp = np.stack([np.arange(n) * 2.0 + 1, -np.arange(n) * 0.5], axis=1)
    good = np.ones(n, bool)
    good[[0, 1]] = False  # edge gap: nothing to interpolate from on one side
    good[5:8] = False  # 3 frames: bridged at 30 fps with 0.1 s
    good[15:19] = False  # 4 frames: too long
    max_gap = max_gap_frames(0.1, 30.0)
    assert max_gap == 3 and max_gap_frames(0.1, 25.0) == 2
    out = fill(np.where(good[:, None], ramp, 1e6), good, max_gap)  # bad frames hold junk
    np.testing.assert_allclose(out[5:8], ramp[5:8])
    assert np.isnan(out[[0, 1]]).all() and np.isnan(out[15:19]).all()
    np.testing.assert_array_equal(out[good], ramp[good])
    np.testing.assert_array_equal(np.flatnonzero(bridgeable(good, max_gap)), [5, 6, 7])
