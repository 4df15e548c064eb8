"""Camera shake: the frame's shift against the background, so the background can follow it.

A hand-held or wind-shaken camera moves the whole image by a pixel or two; against a fixed background
every textured edge then shows as foreground. The shift is found by ECC image alignment (translation
only) of the frame's brightness to the background's, with the person's last place (its bounding box,
padded) masked out so the moving person does not pull the estimate.
"""

from __future__ import annotations

import cv2
import numpy as np

MIN_SHIFT = 0.5  # px: smaller shifts are left alone (a steady camera's frames stay untouched)
MAX_SHIFT = 0.05  # × the frame's smaller side: a larger answer is a failed alignment, not shake
PAD = 0.1  # the person's box is padded by this × its height
CRITERIA = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 1e-4)


def frame_shift(gray: np.ndarray, background_gray: np.ndarray, person: np.ndarray | None,
                background_half: np.ndarray | None = None) -> np.ndarray:
    """(dx, dy) such that the frame at x shows the background at x − (dx, dy); zero when small, when the
    alignment fails, or when undoing it would not bring the frame closer to the background.
    background_half: cv2.pyrDown(background_gray), if already made (it is the same every frame)."""
    mask = np.full(gray.shape, 255, np.uint8)
    if person is not None and person.any():
        x, y, w, h = cv2.boundingRect(person)
        pad = int(np.ceil(PAD * h))
        mask[max(0, y - pad):y + h + pad, max(0, x - pad):x + w + pad] = 0
    frame = gray.astype(np.float32)
    if steady(frame, background_gray, mask, background_half):
        return np.zeros(2)
    warp = np.eye(2, 3, dtype=np.float32)
    try:
        _, warp = cv2.findTransformECC(background_gray, frame, warp, cv2.MOTION_TRANSLATION, CRITERIA,
                                       mask, 3)
    except cv2.error:  # no texture to align on, or no convergence
        return np.zeros(2)
    shift = warp[:, 2].astype(float)
    if not np.all(np.isfinite(shift)) or not MIN_SHIFT <= np.hypot(*shift) <= MAX_SHIFT * min(gray.shape):
        return np.zeros(2)
    # ECC is least squares: something new in view (a passer-by) can pull it. Keep the shift only if it
    # brings the frame closer to the background where most pixels are (median over the unmasked area).
    keep = mask[::2, ::2] > 0
    before = np.median(np.abs(gray[::2, ::2][keep] - background_gray[::2, ::2][keep]))
    moved = shifted(gray.astype(np.float32), -shift)
    after = np.median(np.abs(moved[::2, ::2][keep] - background_gray[::2, ::2][keep]))
    return shift if after < before else np.zeros(2)


def steady(frame: np.ndarray, background_gray: np.ndarray, mask: np.ndarray,
           background_half: np.ndarray | None = None) -> bool:
    """The camera clearly did not move: the same alignment on half-resolution images (a quarter of the
    pixels) finds less than half of MIN_SHIFT. Only then is the full-resolution alignment skipped, so a
    shift it would keep is still measured there, to its precision."""
    small = cv2.pyrDown(frame)
    small_mask = cv2.resize(mask, small.shape[1::-1], interpolation=cv2.INTER_NEAREST)
    warp = np.eye(2, 3, dtype=np.float32)
    try:
        half = cv2.pyrDown(background_gray) if background_half is None else background_half
        _, warp = cv2.findTransformECC(half, small, warp, cv2.MOTION_TRANSLATION, CRITERIA, small_mask, 3)
    except cv2.error:  # let the full-resolution alignment decide
        return False
    shift = 2.0 * warp[:, 2].astype(float)  # half-resolution pixels are two
    return bool(np.all(np.isfinite(shift)) and np.hypot(*shift) < 0.5 * MIN_SHIFT)


def shifted(image: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """The image moved by `shift` (sub-pixel, borders replicated)."""
    m = np.float32([[1, 0, shift[0]], [0, 1, shift[1]]])
    return cv2.warpAffine(image, m, image.shape[1::-1], flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REPLICATE)
