"""Which foreground is the tracked person: kept by identity from frame to frame, not by size alone.

With a figure predicted from the last fits, the person's legs are where that figure's legs can be:
capsules around its sticks, as wide as the body part plus how far each node may be from its
prediction. Foreground below the hip outside that region is cut (a dog whose blob touches the feet, a
passer-by crossing the legs), and of what is left the piece overlapping the previous person most is the
person. Without a figure, the blob overlapping the previous person most is kept; with neither (first
frame, after a loss), the largest blob.
Everything else is `others`: recorded, never tracked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from . import figure

# Half-width of the body part around each stick (figure.STICKS order) as a fraction of standing height:
# neck, upper arms, forearms, trunk, thighs, shanks (Winter's segment widths, rounded up: clothes).
PART_HALF_WIDTH = np.array([0.05, 0.045, 0.045, 0.04, 0.04, 0.11, 0.07, 0.07, 0.05, 0.05])
FOOT_LENGTH = 0.152  # foot length / height (Winter); the foot lies around the ankle
BAND = 0.3  # above the hip, anything within this × height of the figure's columns may be the person


@dataclass(frozen=True)
class PersonPrior:
    """Where the person should be in this frame: the figure predicted from the last fits (input pixels
    of this front end), how far (px) each node may be from it, and the person's height (px)."""

    nodes: np.ndarray  # (11, 2)
    margins: np.ndarray  # (11,)
    height: float
    direction: int  # walking direction: the toes are ahead of the ankle


def body_region(prior: PersonPrior, shape: tuple[int, int]) -> np.ndarray:
    """uint8 0/255 mask of where the prior figure's body can be in this frame: below the hip, capsules
    around the legs as wide as the body part plus the nodes' margins; above it, a band of columns around
    the figure (a figure fitted to an incomplete silhouette, e.g. a head lost against a background of
    its colour, must not keep the head out once it shows)."""
    out = np.zeros(shape, np.uint8)
    h, nodes = prior.height, prior.nodes
    if not np.isfinite(nodes).all() or not h > 0:
        return out

    h = float(h)
    xy = [(round(x), round(y)) for x, y in nodes.tolist()]  # Python floats: the same doubles, less overhead
    margins = prior.margins.tolist()
    for (u, v), w in zip(figure.STICKS, PART_HALF_WIDTH.tolist(), strict=True):
        r = w * h + max(margins[u], margins[v])
        cv2.line(out, xy[u], xy[v], 255, max(1, math.ceil(2 * r)))
    for ankle in (9, 10):  # the foot: the heel a little behind the ankle, the toes well ahead
        toe_x = nodes[ankle, 0].item() + prior.direction * 0.75 * FOOT_LENGTH * h
        width = max(1, math.ceil(2 * (0.04 * h + margins[ankle])))
        cv2.line(out, xy[ankle], (round(toe_x), xy[ankle][1]), 255, width)
    hip_row = max(0, int(np.floor(nodes[6, 1])))
    x0 = max(0, int(np.floor(nodes[:, 0].min() - BAND * h)))
    x1 = min(shape[1], int(np.ceil(nodes[:, 0].max() + BAND * h)) + 1)
    out[:hip_row, x0:x1] = 255
    return out


def components(mask: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """(count, labels, stats) of the 8-connected blobs of a uint8 mask (label 0: background)."""
    return cv2.connectedComponentsWithStats(mask, connectivity=8)


def blob_box(mask: np.ndarray) -> tuple[slice, slice] | None:
    """The mask's bounding box with its top-left corner moved to even coordinates (None when empty):
    labelling that box finds the blobs of the whole mask, numbered in the same order (OpenCV labels
    2×2 blocks in raster order, and the blocks stay aligned), in a fraction of the time."""
    x, y, w, h = cv2.boundingRect(mask)
    if w == 0:
        return None
    return slice(y - y % 2, y + h), slice(x - x % 2, x + w)


def largest(mask: np.ndarray, min_area: int) -> np.ndarray:
    """uint8 0/255 mask of the largest blob (empty when it is smaller than min_area)."""
    out = np.zeros_like(mask)
    box = blob_box(mask)
    if box is None:
        return out
    n, labels, stats = components(mask[box])[:3]
    if n > 1:
        best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        if stats[best, cv2.CC_STAT_AREA] >= min_area:
            out[box] = cv2.compare(labels, best, cv2.CMP_EQ)
    return out


def most_overlapping(mask: np.ndarray, previous: np.ndarray, min_area: int) -> np.ndarray:
    """uint8 mask of the blob sharing most pixels with the previous person (empty if none does)."""
    out = np.zeros_like(mask)
    box = blob_box(mask)
    if box is None:
        return out
    n, labels, stats = components(mask[box])[:3]
    if n <= 1:
        return out
    shared = np.bincount(labels[previous[box] > 0], minlength=n)[1:]
    best = 1 + int(np.argmax(shared))
    if shared[best - 1] > 0 and stats[best, cv2.CC_STAT_AREA] >= min_area:
        out[box] = cv2.compare(labels, best, cv2.CMP_EQ)
    return out


def select_person(mask: np.ndarray, min_area: int, region: np.ndarray | None = None,
                  previous: np.ndarray | None = None) -> np.ndarray:
    """uint8 0/255 person mask out of a cleaned foreground mask: the piece inside the prior figure's
    region that overlaps the previous person most (or its largest), else the blob overlapping the
    previous person most, else the largest blob."""
    if region is not None:
        inside = cv2.bitwise_and(mask, region)
        kept = most_overlapping(inside, previous, min_area) if previous is not None else inside[:0]
        kept = kept if kept.size and kept.any() else largest(inside, min_area)
        if kept.any():
            return kept
    if previous is not None and previous.any():
        kept = most_overlapping(mask, previous, min_area)
        if kept.any():
            return kept
    return largest(mask, min_area)
