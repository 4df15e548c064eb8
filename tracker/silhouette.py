"""Binary silhouette of the moving person: background difference, threshold, the paper's cleanup.

Cleanup is exactly the paper's: erode once, dilate twice, erode once (3×3); then the largest
connected component is kept as the person and its holes are filled.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .person_identity import select_person

KERNEL = np.ones((3, 3), np.uint8)


@dataclass(frozen=True)
class SilhouetteParams:
    """How the difference image becomes a silhouette.

    threshold: a fixed value, "otsu", or None for automatic: just above the background's noise, at
    median + noise_sigmas × the robust σ (MAD) of the difference (most pixels are background).
    """

    threshold: float | str | None = None
    noise_sigmas: float = 7.0  # the max over channels has a heavy tail (compression, noise): stay clear
    gain: bool = True  # undo a global illumination change (per-channel median ratio to the background)
    shadows: bool = True  # colour frames: drop pixels that are the background darkened at the same hue
    shadow_ratio: tuple[float, float] = (0.3, 0.97)  # brightness ratios a shadow can have
    # Cast shadows lie on the ground, so only the lowest part of the foreground (this fraction of its
    # height) is tested: clothes of the background's hue higher up are never taken for shadow.
    shadow_band: float = 0.06
    min_area: int = 20  # a largest blob smaller than this is noise: "no person"
    fill_holes: bool = True
    # Holes up to this fraction of the blob's area are filled (clothing that matches the background);
    # larger enclosed gaps, like the space between two legs whose feet touch, are body shape and stay.
    max_hole_fraction: float = 0.03


def as_gray(image: np.ndarray) -> np.ndarray:
    """uint8 grayscale view of a frame (BGR or gray)."""
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image


CHROMA_WEIGHT = 0.5
CHROMA_SMEAR = 2  # px chroma errors reach beyond an edge after 4:2:0 subsampling and block coding


def channel_differences(frame: np.ndarray, background: np.ndarray, background_ycc: np.ndarray | None = None
                        ) -> tuple[np.ndarray, np.ndarray | None, float]:
    """(|ΔY|, max(|ΔCr|, |ΔCb|) or None for gray, chroma noise weight σ_Y / σ_C) against the background.

    The weight puts chroma in units of the brightness noise (robust σ, each ≥ 1; σ_C the noisier
    chroma channel): video chroma is far less noisy than Y, so there a colour change far above its
    own noise (blue jeans on grey pavement) is found even when its brightness hardly changes."""
    if frame.ndim != background.ndim:
        frame, background = as_gray(frame), as_gray(background)
    if frame.ndim == 2:
        return cv2.absdiff(frame, background), None, 0.0
    if background_ycc is None:
        background_ycc = cv2.cvtColor(background, cv2.COLOR_BGR2YCrCb)
    diff = cv2.absdiff(cv2.cvtColor(frame, cv2.COLOR_BGR2YCrCb), background_ycc)
    dy = np.ascontiguousarray(diff[:, :, 0])
    sigma_c = max(noise_sigma(diff[:, :, 1]), noise_sigma(diff[:, :, 2]), 1.0)
    return dy, cv2.max(diff[:, :, 1], diff[:, :, 2]), max(noise_sigma(dy), 1.0) / sigma_c


def combine(dy: np.ndarray, chroma: np.ndarray | None) -> np.ndarray:
    """The recorded, thresholded difference max(|ΔY|, w·|ΔC|) with w = CHROMA_WEIGHT: codecs subsample
    chroma (4:2:0), so its errors smear about a pixel beyond the body's edges."""
    return dy if chroma is None else cv2.max(dy, cv2.convertScaleAbs(chroma, alpha=CHROMA_WEIGHT))


def difference(frame: np.ndarray, background: np.ndarray,
               background_ycc: np.ndarray | None = None) -> np.ndarray:
    """uint8 colour-aware difference: max(|ΔY|, w·|ΔCr|, w·|ΔCb|) in YCrCb (gray frames: |ΔY|)."""
    dy, chroma, _ = channel_differences(frame, background, background_ycc)
    return combine(dy, chroma)


def compensate_gain(frame: np.ndarray, background: np.ndarray) -> np.ndarray:
    """The frame scaled per channel so its median brightness matches the background's (the person is
    a minority of the pixels, so the medians see the background)."""
    channels = frame.shape[2] if frame.ndim == 3 else 1
    f = frame[::8, ::8].reshape(-1, channels)
    b = background[::8, ::8].reshape(-1, channels)
    g = np.median(b, axis=0) / np.maximum(np.median(f, axis=0), 1.0)
    if np.all(np.abs(g - 1) < 0.01):
        return frame
    return cv2.convertScaleAbs(frame.astype(np.float32) * g.reshape((1, 1, -1) if frame.ndim == 3 else ()))


def shadow_pixels(frame: np.ndarray, background: np.ndarray, candidates: np.ndarray, noise: float,
                  ratio: tuple[float, float], band: float = 1.0) -> np.ndarray:
    """Among the candidate pixels of a colour frame in the lowest `band` of their height, those that are
    the background darkened at its own hue: brightness ratio a = f·b / b·b within `ratio` and colour
    residual |f − a·b| within 3 × the noise."""
    out = np.zeros(candidates.shape, bool)
    rows = np.flatnonzero(candidates.any(axis=1))
    if rows.size == 0:
        return out
    first = int(np.ceil(rows[-1] - band * (rows[-1] - rows[0] + 1)))
    ys, xs = np.nonzero(candidates[first:])
    ys = ys + first
    f = frame[ys, xs].astype(np.float32)
    b = background[ys, xs].astype(np.float32)
    a = (f * b).sum(1) / np.maximum((b * b).sum(1), 1.0)
    residual = np.linalg.norm(f - a[:, None] * b, axis=1)
    is_shadow = (a >= ratio[0]) & (a <= ratio[1]) & (residual <= max(3.0, 3.0 * noise))
    out[ys[is_shadow], xs[is_shadow]] = True
    return out


def noise_sigma(diff: np.ndarray) -> float:
    """Robust σ of the background's difference noise (MAD of a subsample)."""
    sample = diff[::4, ::4].ravel().astype(np.float32)
    return 1.4826 * float(np.median(np.abs(sample - np.median(sample))))


def noise_floor(diff: np.ndarray, sigmas: float, noise: float | None = None) -> float:
    """Threshold floor from the background noise: median + sigmas · robust σ (MAD) of the difference."""
    med = float(np.median(diff[::4, ::4]))
    return med + sigmas * max(noise_sigma(diff) if noise is None else noise, 1.0)


def threshold_value(diff: np.ndarray, params: SilhouetteParams, noise: float | None = None) -> float:
    """The threshold used on a difference image: fixed, Otsu's, or the automatic noise-based one."""
    floor = noise_floor(diff, params.noise_sigmas, noise)
    if params.threshold == "otsu":
        otsu, _ = cv2.threshold(diff, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
        return max(float(otsu), floor)
    if params.threshold is not None:
        return float(params.threshold)
    return floor


def clean(mask: np.ndarray) -> np.ndarray:
    """The paper's morphology on a uint8 0/255 mask: erode once, dilate twice, erode once (3×3)."""
    mask = cv2.erode(mask, KERNEL, iterations=1, borderType=cv2.BORDER_REPLICATE)
    mask = cv2.dilate(mask, KERNEL, iterations=2, borderType=cv2.BORDER_REPLICATE)
    return cv2.erode(mask, KERNEL, iterations=1, borderType=cv2.BORDER_REPLICATE)


def largest_component(mask: np.ndarray, min_area: int) -> np.ndarray:
    """uint8 0/255 mask of the largest 8-connected blob (empty when it is smaller than min_area)."""
    out = np.zeros_like(mask)
    x, y, w, h = cv2.boundingRect(mask)
    if w == 0:
        return out
    crop = mask[y:y + h, x:x + w]
    n, labels, stats, _ = cv2.connectedComponentsWithStats(crop, connectivity=8)
    if n <= 1:
        return out
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[best, cv2.CC_STAT_AREA] >= min_area:
        out[y:y + h, x:x + w][labels == best] = 255
    return out


def fill_holes(mask: np.ndarray, max_area: float = np.inf) -> np.ndarray:
    """Fill the background regions of a uint8 0/255 mask that do not touch the image border and are at
    most max_area pixels large."""
    x, y, w, h = cv2.boundingRect(mask)
    if w == 0:
        return mask
    crop = cv2.copyMakeBorder(mask[y:y + h, x:x + w], 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(cv2.bitwise_not(crop), connectivity=4)
    outside = labels[0, 0]
    small = [i for i in range(n) if i != outside and stats[i, cv2.CC_STAT_AREA] <= max_area]
    out = mask.copy()
    if small:
        fill = np.isin(labels[1:-1, 1:-1], small)
        out[y:y + h, x:x + w][fill] = 255
    return out


def without(mask: np.ndarray, exclude: np.ndarray) -> np.ndarray:
    """uint8 mask with the excluded pixels removed, and opened (3×3) around them: the thin rims an
    excluded blob leaves (edge pixels that mix its colour with the background's) go with it."""
    drop = exclude & (mask > 0)
    if not drop.any():
        return mask
    out = np.where(drop, 0, mask).astype(np.uint8)
    near = cv2.dilate(drop.astype(np.uint8), KERNEL, iterations=2) > 0
    opened = cv2.dilate(cv2.erode(out, KERNEL), KERNEL)
    return np.where(near, opened, out).astype(np.uint8)


def foreground(diff: np.ndarray, params: SilhouetteParams, chroma: np.ndarray | None = None,
               chroma_weight: float = 0.0) -> tuple[np.ndarray, float, float]:
    """(bool raw foreground, threshold, noise σ) of a combined difference; where chroma is cleaner than
    brightness (chroma_weight > CHROMA_WEIGHT), chroma_weight·|ΔC| above the threshold also counts,
    one pixel inside its own region (the codec's chroma smear beyond the body's edges is left out)."""
    noise = noise_sigma(diff)
    t = threshold_value(diff, params, noise)
    fg = diff > t
    if chroma is not None and chroma_weight > CHROMA_WEIGHT:
        strong = cv2.convertScaleAbs(chroma, alpha=chroma_weight) > t
        fg |= cv2.erode(np.where(strong, 255, 0).astype(np.uint8), KERNEL, iterations=CHROMA_SMEAR) > 0
    return fg, t, noise


def silhouette_from_difference(diff: np.ndarray, params: SilhouetteParams,
                               frame: np.ndarray | None = None,
                               background: np.ndarray | None = None,
                               chroma: np.ndarray | None = None,
                               chroma_weight: float = 0.0,
                               region: np.ndarray | None = None,
                               previous: np.ndarray | None = None,
                               exclude: np.ndarray | None = None) -> tuple[np.ndarray, float, np.ndarray]:
    """(bool silhouette, threshold used, bool other foreground) from a difference image (and, for colour
    frames, the raw chroma difference with its noise weight, and the frame for shadows). The person is
    chosen by `person_identity.select_person` (region: where the prior figure can be; previous: the
    previous person mask); `exclude` (bool) is foreground known not to be the person (`leg_appearance`)."""
    fg, t, noise = foreground(diff, params, chroma, chroma_weight)
    if params.shadows and frame is not None and frame.ndim == 3 and background is not None \
            and background.ndim == 3 and fg.any():
        fg &= ~shadow_pixels(frame, background, fg, noise, params.shadow_ratio, params.shadow_band)
    cleaned = clean(np.where(fg, 255, 0).astype(np.uint8))
    kept = cleaned if exclude is None else without(cleaned, exclude)
    if region is None and previous is None:
        mask = largest_component(kept, params.min_area)
    else:
        mask = select_person(kept, params.min_area, region, previous)
    if params.fill_holes and mask.any():
        mask = fill_holes(mask, params.max_hole_fraction * cv2.countNonZero(mask))
        if exclude is not None:
            mask[exclude] = 0  # a hole left by an excluded piece inside the person stays open
    return mask > 0, t, (cleaned > 0) & (mask == 0)


def extract_silhouette(frame: np.ndarray, background: np.ndarray,
                       params: SilhouetteParams = SilhouetteParams()) -> np.ndarray:
    """Bool silhouette of the person in a frame (the largest blob); all False when nobody is there."""
    return segment(frame, background, params)[1]


def segment(frame: np.ndarray, background: np.ndarray, params: SilhouetteParams = SilhouetteParams(),
            background_ycc: np.ndarray | None = None, region: np.ndarray | None = None,
            previous: np.ndarray | None = None, exclude: np.ndarray | None = None
            ) -> tuple[np.ndarray, np.ndarray, float]:
    """(difference image, bool silhouette, threshold) of a frame against the background (whose YCrCb
    conversion may be given, to convert it once per run); region/previous keep the person by identity."""
    return segment_all(frame, background, params, background_ycc, region, previous, exclude)[:3]


def segment_all(frame: np.ndarray, background: np.ndarray, params: SilhouetteParams = SilhouetteParams(),
                background_ycc: np.ndarray | None = None, region: np.ndarray | None = None,
                previous: np.ndarray | None = None, exclude: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """`segment` plus the bool mask of the other foreground (blobs and pieces not taken as the person)."""
    if params.gain:
        frame = compensate_gain(frame, background)
    dy, chroma, weight = channel_differences(frame, background, background_ycc)
    diff = combine(dy, chroma)
    sil, t, others = silhouette_from_difference(diff, params, frame, background, chroma, weight, region,
                                                previous, exclude)
    return diff, sil, t, others
