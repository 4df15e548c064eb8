"""Silhouette details: hole filling keeps the gap between legs, shadows go only where shadows fall; the fast
medians, gain table and shared colour conversion give exactly the plain computations' results."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tracker.silhouette import (
    SilhouetteParams,
    channel_medians,
    channel_noise,
    compensate_gain,
    fill_holes,
    gain_medians,
    median_and_noise,
    segment,
    segment_all,
    shadow_pixels,
)


def test_small_holes_fill_but_the_gap_between_legs_stays():
    mask = np.zeros((60, 60), np.uint8)
    mask[5:55, 10:50] = 255
    mask[10:13, 20:23] = 0  # a camouflage hole: 9 px
    mask[25:50, 25:35] = 0  # an enclosed gap: 250 px, like two legs whose feet touch
    out = fill_holes(mask, 0.03 * np.count_nonzero(mask))
    assert out[11, 21] == 255
    assert np.all(out[25:50, 25:35] == 0)
    assert np.all(fill_holes(mask)[25:50, 25:35] == 255)  # without a bound every hole fills


def colour_scene():
    rng = np.random.default_rng(0)
    bg = np.clip(rng.normal(150, 20, (80, 60, 3)), 0, 255).astype(np.uint8)
    frame = bg.copy()
    frame[10:70, 25:35] = (40, 90, 40)  # a green "person"
    frame[20:40, 25:35] = (bg[20:40, 25:35] * 0.6).astype(np.uint8)  # clothes of the background's hue
    frame[68:72, 15:45] = (bg[68:72, 15:45] * 0.6).astype(np.uint8)  # a cast shadow on the ground
    return frame, bg


def test_shadows_are_removed_only_at_the_bottom():
    frame, bg = colour_scene()
    _, with_removal, _ = segment(frame, bg, SilhouetteParams())
    _, without, _ = segment(frame, bg, SilhouetteParams(shadows=False))
    assert without[69, 16:24].all() and not with_removal[69, 16:24].any()  # shadow beside the feet
    assert with_removal[25:35, 27:33].all()  # the background-hued clothes higher up stay body


def test_global_gain_change_is_compensated():
    frame, bg = colour_scene()
    darker = (frame * 0.75).astype(np.uint8)
    _, sil, t = segment(darker, bg, SilhouetteParams(shadows=False))
    _, ref, t_ref = segment(frame, bg, SilhouetteParams(shadows=False))
    assert (sil & ref).sum() / (sil | ref).sum() > 0.95
    assert t == t_ref  # the threshold stays at the noise level: faint clothing is still seen
    _, _, t_naive = segment(darker, bg, SilhouetteParams(gain=False, shadows=False))
    assert t_naive > 3 * t_ref  # uncompensated, the whole background's change raises it


def test_histogram_medians_are_numpys():
    """The front end's medians (background level, MAD noise, per-channel gain) come from histograms; they
    are exactly np.median's values, halves of the two middle values included."""
    rng = np.random.default_rng(7)
    for trial in range(300):
        h, w = (int(v) for v in rng.integers(1, 50, 2))
        top = int(rng.choice([2, 5, 40, 256]))
        diff = rng.integers(0, top, (h, w)).astype(np.uint8)
        sample = diff[::4, ::4].ravel().astype(np.float32)
        mad = np.median(np.abs(sample - np.median(sample)))
        assert median_and_noise(diff) == (float(np.median(diff[::4, ::4])), 1.4826 * float(mad))
        values = rng.integers(0, top, (h * w, 1 + trial % 3)).astype(np.uint8)
        assert np.array_equal(channel_medians(values), np.median(values, axis=0))
        three = values.reshape(h, w, -1)
        assert channel_noise(three) == [median_and_noise(three[:, :, c])[1] for c in range(three.shape[2])]


@pytest.mark.parametrize("colour", [True, False])
def test_gain_lookup_table_equals_the_formula(colour):
    """The gain is applied as a 256-entry table built with the same float product and rounding as the
    per-pixel formula, so every pixel comes out the same (ties at .5 included)."""
    rng = np.random.default_rng(8 + colour)
    for _ in range(40):
        shape = (int(rng.integers(16, 70)), int(rng.integers(16, 70))) + ((3,) if colour else ())
        frame = rng.integers(0, 256, shape).astype(np.uint8)
        background = np.clip(frame * rng.uniform(0.4, 1.8, 3 if colour else 1), 0, 255).astype(np.uint8)
        channels = 3 if colour else 1
        g = (np.median(background[::8, ::8].reshape(-1, channels), axis=0)
             / np.maximum(np.median(frame[::8, ::8].reshape(-1, channels), axis=0), 1.0))
        out = compensate_gain(frame, background)
        given = compensate_gain(frame, background, gain_medians(background))  # (the front end's, made once)
        assert given is out if out is frame else np.array_equal(given, out)
        if np.all(np.abs(g - 1) < 0.01):
            assert out is frame
            continue
        ref = cv2.convertScaleAbs(frame.astype(np.float32) * g.reshape((1, 1, -1) if colour else ()))
        assert out.dtype == np.uint8 and np.array_equal(out, ref)


def test_shared_colour_conversion_changes_nothing():
    """segment_all given the frame's YCrCb and the background's gain medians (made once by the front end)
    gives what it computes itself, with and without a gain change."""
    frame, bg = colour_scene()
    for f in (frame, (frame * 0.8).astype(np.uint8)):
        ycc = cv2.cvtColor(f, cv2.COLOR_BGR2YCrCb)
        own = segment_all(f, bg)
        for shared in (segment_all(f, bg, frame_ycc=ycc),
                       segment_all(f, bg, frame_ycc=ycc, background_medians=gain_medians(bg))):
            assert all(np.array_equal(a, b) for a, b in zip(own, shared, strict=True))


def test_shadow_band_of_the_whole_height_starts_at_the_top_row():
    """band = 1 tests every candidate row, also when the foreground starts at row 0."""
    frame, bg = colour_scene()
    dark = (bg * 0.6).astype(np.uint8)  # all of it the background darkened at its own hue
    candidates = np.zeros(bg.shape[:2], bool)
    candidates[0:30, 5:20] = True
    shadow = shadow_pixels(dark, bg, candidates, 1.0, (0.3, 0.97), band=1.0)
    assert np.array_equal(shadow, candidates)


def test_gain_with_precomputed_medians_of_a_background_of_other_channels():
    """A gray video with a colour background.png: the background's own (3-channel) medians are not the
    frame's, so compensate_gain takes the background's values as the frame's channel count sees them."""
    rng = np.random.default_rng(11)
    background = rng.integers(60, 200, (48, 64, 3)).astype(np.uint8)
    frame = np.clip(cv2.cvtColor(background, cv2.COLOR_BGR2GRAY) * 0.7, 0, 255).astype(np.uint8)
    want = compensate_gain(frame, background)
    assert want is not frame  # the gain is applied
    assert np.array_equal(compensate_gain(frame, background, gain_medians(background)), want)
