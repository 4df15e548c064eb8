"""Person identity: blobs are labelled in their bounding box only, with exactly the whole frame's labels."""

from __future__ import annotations

import cv2
import numpy as np

from tracker.person_identity import blob_box, largest, most_overlapping


def random_masks(seed: int, n: int):
    """Random speckled blobs at random places (both parities of the corner) in a larger frame."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        h, w = (int(v) for v in rng.integers(4, 70, 2))
        out = np.zeros((h + 12, w + 12), np.uint8)
        y, x = (int(v) for v in rng.integers(0, 12, 2))
        out[y:y + h, x:x + w] = np.where(rng.random((h, w)) < rng.uniform(0.05, 0.6), 255, 0)
        yield rng, out


def test_box_labels_equal_the_whole_frames():
    for _, mask in random_masks(0, 400):
        box = blob_box(mask)
        _, full = cv2.connectedComponents(mask, connectivity=8)
        if box is None:
            assert not full.any()
            continue
        _, crop = cv2.connectedComponents(mask[box], connectivity=8)
        assert np.array_equal(crop, full[box])
        assert not full[~np.pad(np.ones_like(crop, bool), ((box[0].start, mask.shape[0] - box[0].stop),
                                                          (box[1].start, mask.shape[1] - box[1].stop)))].any()


def whole_frame_largest(mask: np.ndarray, min_area: int) -> np.ndarray:
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    out = np.zeros_like(mask)
    if n > 1:
        best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        if stats[best, cv2.CC_STAT_AREA] >= min_area:
            out[labels == best] = 255
    return out


def whole_frame_most_overlapping(mask: np.ndarray, previous: np.ndarray, min_area: int) -> np.ndarray:
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    out = np.zeros_like(mask)
    if n > 1:
        shared = np.bincount(labels[previous > 0], minlength=n)[1:]
        best = 1 + int(np.argmax(shared))
        if shared[best - 1] > 0 and stats[best, cv2.CC_STAT_AREA] >= min_area:
            out[labels == best] = 255
    return out


def test_blob_choices_equal_whole_frame_labelling():
    """Ties in area or overlap (frequent on these speckles) go to the same blob as on the whole frame."""
    for rng, mask in random_masks(1, 300):
        previous = np.where(rng.random(mask.shape) < 0.3, 255, 0).astype(np.uint8)
        for min_area in (1, 3):
            assert np.array_equal(largest(mask, min_area), whole_frame_largest(mask, min_area))
            assert np.array_equal(most_overlapping(mask, previous, min_area),
                                  whole_frame_most_overlapping(mask, previous, min_area))
