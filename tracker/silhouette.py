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


def channel_differences(frame: np.ndarray, background: np.ndarray, background_ycc: np.ndarray | None = None,
                        frame_ycc: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None, float]:
    """(|ΔY|, max(|ΔCr|, |ΔCb|) or None for gray, chroma noise weight σ_Y / σ_C) against the background.

    The weight puts chroma in units of the brightness noise (robust σ, each ≥ 1; σ_C the noisier
    chroma channel): video chroma is far less noisy than Y, so there a colour change far above its
    own noise (blue jeans on grey pavement) is found even when its brightness hardly changes.
    frame_ycc: the frame's YCrCb, if already converted."""
    if frame.ndim != background.ndim:
        frame, background = as_gray(frame), as_gray(background)
    if frame.ndim == 2:
        return cv2.absdiff(frame, background), None, 0.0
    if background_ycc is None:
        background_ycc = cv2.cvtColor(background, cv2.COLOR_BGR2YCrCb)
    if frame_ycc is None:
        frame_ycc = cv2.cvtColor(frame, cv2.COLOR_BGR2YCrCb)
    diff = cv2.absdiff(frame_ycc, background_ycc)
    dy, dcr, dcb = cv2.split(diff)
    noise = channel_noise(diff)  # noise_sigma of each channel, from one histogram
    return dy, cv2.max(dcr, dcb), max(noise[0], 1.0) / max(noise[1], noise[2], 1.0)


def combine(dy: np.ndarray, chroma: np.ndarray | None) -> np.ndarray:
    """The recorded, thresholded difference max(|ΔY|, w·|ΔC|) with w = CHROMA_WEIGHT: codecs subsample
    chroma (4:2:0), so its errors smear about a pixel beyond the body's edges."""
    return dy if chroma is None else cv2.max(dy, cv2.convertScaleAbs(chroma, alpha=CHROMA_WEIGHT))


def difference(frame: np.ndarray, background: np.ndarray,
               background_ycc: np.ndarray | None = None) -> np.ndarray:
    """uint8 colour-aware difference: max(|ΔY|, w·|ΔCr|, w·|ΔCb|) in YCrCb (gray frames: |ΔY|)."""
    dy, chroma, _ = channel_differences(frame, background, background_ycc)
    return combine(dy, chroma)


def compensate_gain(frame: np.ndarray, background: np.ndarray,
                    background_medians: np.ndarray | None = None) -> np.ndarray:
    """The frame scaled per channel so its median brightness matches the background's (the person is
    a minority of the pixels, so the medians see the background). background_medians: the background's
    `gain_medians`, if already computed (they are the same every frame; used when the background has as
    many channels as the frame)."""
    channels = frame.shape[2] if frame.ndim == 3 else 1
    f = frame[::8, ::8].reshape(-1, channels)
    if background_medians is None or background.ndim != frame.ndim:
        background_medians = channel_medians(background[::8, ::8].reshape(-1, channels))
    g = background_medians / np.maximum(channel_medians(f), 1.0)
    if np.all(np.abs(g - 1) < 0.01):
        return frame
    if frame.dtype != np.uint8 or frame.size < 256:
        shape = (1, 1, -1) if frame.ndim == 3 else ()
        return cv2.convertScaleAbs(frame.astype(np.float32) * g.reshape(shape))
    # uint8: the same product and rounding for each of the 256 values, applied as a lookup table (tiny
    # arrays are left to the formula: OpenCV rounds a few elements by another code path than many)
    lut = cv2.convertScaleAbs(np.arange(256, dtype=np.float32)[:, None] * g[None, :])
    return cv2.LUT(frame, lut.reshape(256, 1, channels) if frame.ndim == 3 else lut.reshape(256))


def gain_medians(image: np.ndarray) -> np.ndarray:
    """The per-channel medians compensate_gain compares (of every 8th pixel of every 8th row)."""
    return channel_medians(image[::8, ::8].reshape(-1, image.shape[2] if image.ndim == 3 else 1))


def channel_medians(values: np.ndarray) -> np.ndarray:
    """float64 median of each column of an (n, channels) array, as np.median(values, axis=0) gives it;
    uint8 columns by one histogram (a few times faster than sorting)."""
    n, channels = values.shape
    if values.dtype != np.uint8 or n == 0:
        return np.median(values, axis=0)
    hist = np.bincount((values + np.arange(channels, dtype=np.int32) * 256).ravel(), minlength=256 * channels)
    cum = hist.reshape(channels, 256).cumsum(axis=1)
    lo = (cum <= (n - 1) // 2).sum(axis=1)  # the ((n − 1) // 2)-th and (n // 2)-th smallest values
    hi = (cum <= n // 2).sum(axis=1)
    return (lo + hi) / 2.0


def shadow_pixels(frame: np.ndarray, background: np.ndarray, candidates: np.ndarray, noise: float,
                  ratio: tuple[float, float], band: float = 1.0) -> np.ndarray:
    """Among the candidate pixels of a colour frame in the lowest `band` of their height, those that are
    the background darkened at its own hue: brightness ratio a = f·b / b·b within `ratio` and colour
    residual |f − a·b| within 3 × the noise."""
    out = np.zeros(candidates.shape, bool)
    out[shadow_points(frame, background, candidates, noise, ratio, band)] = True
    return out


def shadow_points(frame: np.ndarray, background: np.ndarray, candidates: np.ndarray, noise: float,
                  ratio: tuple[float, float], band: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """`shadow_pixels` as (rows, columns) of the shadow pixels (candidates: bool, or uint8 nonzero)."""
    x0, y0, w, h = cv2.boundingRect(candidates.view(np.uint8) if candidates.dtype == bool else candidates)
    if w == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    first = max(0, int(np.ceil(y0 + h - 1 - band * h)))  # band = 1 from the top row: not row −1
    ys, xs = np.divmod(np.flatnonzero(candidates[first:]), candidates.shape[1])  # np.nonzero, faster
    ys = ys + first
    f = frame[ys, xs].astype(np.float32)
    b = background[ys, xs].astype(np.float32)
    a = (f * b).sum(1) / np.maximum((b * b).sum(1), 1.0)
    residual = np.linalg.norm(f - a[:, None] * b, axis=1)
    is_shadow = (a >= ratio[0]) & (a <= ratio[1]) & (residual <= max(3.0, 3.0 * noise))
    return ys[is_shadow], xs[is_shadow]


def median_and_noise(diff: np.ndarray) -> tuple[float, float]:
    """(median, robust σ = 1.4826 × MAD) of a subsample of a difference image: the background's level and
    noise. uint8 images by one histogram, exactly the values of np.median (halves of two middle values)."""
    sample = diff[::4, ::4]
    if sample.dtype != np.uint8 or sample.size == 0:
        flat = sample.ravel().astype(np.float32)
        med = float(np.median(flat))
        return float(np.median(sample)), 1.4826 * float(np.median(np.abs(flat - np.float32(med))))
    n = sample.size
    hist = np.bincount(sample.ravel(), minlength=256)
    cum = np.cumsum(hist)
    lo, hi = np.searchsorted(cum, [(n - 1) // 2, n // 2], side="right")
    twice = int(lo + hi)  # 2 × median: deviations are counted in halves, as exact integers
    dev = np.bincount(np.abs(2 * np.arange(256) - twice), weights=hist, minlength=2 * 256)
    dcum = np.cumsum(dev)
    dlo, dhi = np.searchsorted(dcum, [(n - 1) // 2, n // 2], side="right")
    return twice / 2.0, 1.4826 * float((dlo + dhi) / 4.0)


def channel_noise(diff: np.ndarray) -> list[float]:
    """`noise_sigma` of each channel of an (H, W, C) uint8 difference, from one histogram per channel."""
    sample = diff[::4, ::4]
    channels = diff.shape[2]
    n = sample.shape[0] * sample.shape[1]
    if n == 0:
        return [noise_sigma(diff[:, :, c]) for c in range(channels)]
    span = np.arange(channels) * 256
    hist = np.concatenate([np.bincount(sample[:, :, c].ravel(), minlength=256) for c in range(channels)])
    cum = hist.reshape(channels, 256).cumsum(axis=1)
    twice = (cum <= (n - 1) // 2).sum(axis=1) + (cum <= n // 2).sum(axis=1)  # 2 × median per channel
    dev = np.abs(2 * np.arange(256)[None, :] - twice[:, None]) + 2 * span[:, None]  # 2·|v − median|
    dcum = np.bincount(dev.ravel(), weights=hist, minlength=512 * channels).reshape(channels, 512).cumsum(1)
    mad = ((dcum <= (n - 1) // 2).sum(axis=1) + (dcum <= n // 2).sum(axis=1)) / 4.0
    return [1.4826 * float(m) for m in mad]


def noise_sigma(diff: np.ndarray) -> float:
    """Robust σ of the background's difference noise (MAD of a subsample)."""
    return median_and_noise(diff)[1]


def noise_floor(diff: np.ndarray, sigmas: float, noise: float | None = None,
                level: tuple[float, float] | None = None) -> float:
    """Threshold floor from the background noise: median + sigmas · robust σ (MAD) of the difference
    (level: its `median_and_noise`, if known)."""
    med, sigma = median_and_noise(diff) if level is None else level
    return med + sigmas * max(sigma if noise is None else noise, 1.0)


def threshold_value(diff: np.ndarray, params: SilhouetteParams, noise: float | None = None,
                    level: tuple[float, float] | None = None) -> float:
    """The threshold used on a difference image: fixed, Otsu's, or the automatic noise-based one."""
    floor = noise_floor(diff, params.noise_sigmas, noise, level)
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
    small = stats[:, cv2.CC_STAT_AREA] <= max_area
    small[labels[0, 0]] = False  # the outside
    out = mask.copy()
    if small.any():
        fill = small[labels[1:-1, 1:-1]]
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
    fg, t, noise = foreground_mask(diff, params, chroma, chroma_weight)
    return fg > 0, t, noise


def above(image: np.ndarray, t: float) -> np.ndarray:
    """uint8 0/255 mask of image > t for a uint8 image (OpenCV compares with floor(t), the same there)."""
    return cv2.threshold(image, t, 255, cv2.THRESH_BINARY)[1]


def foreground_mask(diff: np.ndarray, params: SilhouetteParams, chroma: np.ndarray | None = None,
                    chroma_weight: float = 0.0) -> tuple[np.ndarray, float, float]:
    """`foreground` with the mask as uint8 0/255 (what the morphology takes)."""
    level = median_and_noise(diff)
    noise = level[1]
    t = threshold_value(diff, params, noise, level)
    fg = above(diff, t) if diff.dtype == np.uint8 else np.where(diff > t, 255, 0).astype(np.uint8)
    if chroma is not None and chroma_weight > CHROMA_WEIGHT:
        strong = above(cv2.convertScaleAbs(chroma, alpha=chroma_weight), t)
        fg = cv2.bitwise_or(fg, cv2.erode(strong, KERNEL, iterations=CHROMA_SMEAR))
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
    fg, t, noise = foreground_mask(diff, params, chroma, chroma_weight)
    if params.shadows and frame is not None and frame.ndim == 3 and background is not None \
            and background.ndim == 3:
        fg[shadow_points(frame, background, fg, noise, params.shadow_ratio, params.shadow_band)] = 0
    cleaned = clean(fg)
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
                previous: np.ndarray | None = None, exclude: np.ndarray | None = None,
                frame_ycc: np.ndarray | None = None, background_medians: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """`segment` plus the bool mask of the other foreground (blobs and pieces not taken as the person);
    frame_ycc: the frame's YCrCb, if already converted (used when the gain leaves the frame as it is);
    background_medians: the background's gain_medians, if already computed."""
    given = frame
    if params.gain:
        frame = compensate_gain(frame, background, background_medians)
    dy, chroma, weight = channel_differences(frame, background, background_ycc,
                                             frame_ycc if frame is given and frame.ndim == 3 else None)
    diff = combine(dy, chroma)
    sil, t, others = silhouette_from_difference(diff, params, frame, background, chroma, weight, region,
                                                previous, exclude)
    return diff, sil, t, others
