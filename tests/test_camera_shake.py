"""Camera shake: a known sub-pixel shift of a textured background is measured; a steady frame gives zero."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tracker.camera_shake import frame_shift, shifted


def textured(seed: int, shape=(120, 160)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    noise = rng.normal(128, 40, shape).astype(np.float32)
    return np.clip(cv2.GaussianBlur(noise, (0, 0), 2.0) * 3 - 256, 0, 255).astype(np.float32)


@pytest.mark.parametrize("shift", [(1.3, -0.8), (-0.6, 0.0), (0.0, 1.7)])
def test_known_shift_is_measured(shift):
    background = textured(1)
    frame = shifted(background, np.array(shift))
    person = np.zeros(background.shape, np.uint8)
    person[40:90, 70:90] = 1
    frame[40:90, 70:90] = 20  # the person, masked out of the alignment
    half = cv2.pyrDown(background)
    found = frame_shift(frame.astype(np.uint8), background, person)
    np.testing.assert_allclose(found, shift, atol=0.1)
    # the background's half resolution, made once by the front end, changes nothing
    assert np.array_equal(frame_shift(frame.astype(np.uint8), background, person, half), found)


def test_steady_frame_is_zero():
    background = textured(2)
    rng = np.random.default_rng(3)
    frame = np.clip(background + rng.normal(0, 2, background.shape), 0, 255).astype(np.uint8)
    assert np.array_equal(frame_shift(frame, background, None, cv2.pyrDown(background)), np.zeros(2))
