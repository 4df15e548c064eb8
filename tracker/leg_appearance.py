"""Colour cut at the legs: what touches the person's legs (a dog, a bag, a passer-by) is told from the legs
by colour, against two models learnt as the run goes.

The person's model is learnt from the cores of the predicted thighs (the legs' own clothes; the upper
body is left out: a white shirt may match a white dog), the other model from the pieces of foreground
below the hip that the person's region leaves out and that are larger than a foot (what walks at his
feet), in colours untypical of the person. Once both have seen enough pixels, a piece below mid-thigh
larger than a foot whose colour is far likelier under the other model than under the person's is not
the person. Either model empty (no one else ever near the legs, gray video) cuts nothing.
"""

from __future__ import annotations

import cv2
import numpy as np

from .person_identity import FOOT_LENGTH, PersonPrior

# YCrCb histogram bins: brightness coarse (shading changes along a limb), chroma fine (clothes differ).
BINS = (8, 32, 32)
RATIO = 4.0  # a pixel is the other's when its colour is this much likelier under the other model
DECAY = 0.9  # per frame learnt: the models follow slow lighting changes over about ten frames
MIN_PIXELS = 0.01  # either model needs this × height² pixels (as of a few frames) before anything is cut
THIGH_CORE = 0.02  # half-width of a thigh's core (× height): inside the leg whatever the clothes
THIGH_SPAN = (0.15, 0.8)  # the part of the hip → knee stick whose core is learnt (clear of hip and knee)
# Only from halfway down the thighs is anything cut: clothes of the upper body hang below the hip joint
# (a white shirt's hem over a white dog's colour), the legs alone are below that.
CUT_FROM = 0.5

# A piece of the other's colour is cut only when it is larger than a foot (FOOT_LENGTH × 0.08 heights) by
# half: the person's shoes are never seen on the thighs, so their colour is no help; their size is.
MIN_PIECE = 1.5 * FOOT_LENGTH * 0.08
WINDOW = 0.5  # the colours are compared this many heights either side of the figure (a dog, a bag at hand)


def without_small(mask: np.ndarray, min_area: float) -> np.ndarray:
    """The bool mask without its 8-connected pieces smaller than min_area pixels."""
    mask = mask.astype(np.uint8)
    out = np.zeros(mask.shape, bool)
    x, y, w, h = cv2.boundingRect(mask)  # the pieces are labelled within their bounding box only
    if w == 0:
        return out
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask[y:y + h, x:x + w], connectivity=8)
    keep = stats[:, cv2.CC_STAT_AREA] >= min_area
    keep[0] = False
    out[y:y + h, x:x + w] = keep[labels]
    return out


def window(priors: list[PersonPrior], shape: tuple[int, int], top: float) -> tuple[slice, slice]:
    """(rows, columns) from row `top` down, within WINDOW heights of the figures' nodes sideways: the only
    part of the frame where what touches the legs can be."""
    h = priors[0].height
    x0 = min(float(p.nodes[:, 0].min()) for p in priors) - WINDOW * h
    x1 = max(float(p.nodes[:, 0].max()) for p in priors) + WINDOW * h
    return (slice(min(max(0, int(np.ceil(top))), shape[0]), shape[0]),
            slice(max(0, int(np.floor(x0))), min(shape[1], int(np.ceil(x1)) + 1)))


# BINS are powers of two: v · n // 256 is v >> (8 − log2 n), the same integers in fewer passes
_SHIFTS = np.array([9 - int(n).bit_length() for n in BINS], np.int32)
_BY_SHIFTS = all(1 << (8 - int(s)) == n for s, n in zip(_SHIFTS, BINS, strict=True))


def bin_index(ycc: np.ndarray) -> np.ndarray:
    """Flat histogram bin of each YCrCb pixel (…, 3) uint8: (q_Y · n_Cr + q_Cr) · n_Cb + q_Cb with
    q = v · n // 256 per channel."""
    if _BY_SHIFTS and ycc.dtype == np.uint8:
        q = ycc.astype(np.int32)
        q >>= _SHIFTS
        return (q[..., 0] * BINS[1] + q[..., 1]) * BINS[2] + q[..., 2]
    q = [ycc[..., c].astype(np.int32) * n // 256 for c, n in enumerate(BINS)]
    return (q[0] * BINS[1] + q[1]) * BINS[2] + q[2]


# Relative margin by which the cumulated mass must clear `mass` for ColourModel.typical to decide among the
# seen bins: the float sums of ≤ 8192 counts, in any order, are within ~2e-12 of the exact ones.
MASS_MARGIN = 1e-9


class ColourModel:
    """A decaying colour histogram with a smoothed density (neighbouring bins share their counts)."""

    def __init__(self) -> None:
        self.counts = np.zeros(int(np.prod(BINS)))
        self._density: np.ndarray | None = None
        self._typical: tuple[float, float] | None = None  # (mass, level) of the current density

    @property
    def total(self) -> float:
        return float(self.counts.sum())

    def add(self, bins: np.ndarray) -> None:
        self.counts = DECAY * self.counts + np.bincount(bins, minlength=self.counts.size)
        self._density = self._typical = None

    def density(self) -> np.ndarray:
        """Probability per bin, blurred over neighbouring bins, with a floor of one count spread over all
        bins (an unseen colour is unlikely, not impossible)."""
        if self._density is None:
            h = self.smoothed().astype(np.float64) + 1.0 / self.counts.size
            self._density = h / h.sum()
        return self._density

    def smoothed(self) -> np.ndarray:
        """The counts blurred over neighbouring bins (float32, flat): what density() normalises."""
        h = cv2.blur(self.counts.reshape(BINS[0], -1).astype(np.float32), (3, 1))
        h = h.reshape(BINS)
        return np.stack([cv2.blur(h[i], (3, 3)) for i in range(BINS[0])]).ravel()

    def typical(self, mass: float = 0.9) -> float:
        """The density above which this much of the model's own pixels lie: colours below it are not
        typical of the model."""
        if self._typical is None or self._typical[0] != mass:
            level = self._typical_among_seen(mass)
            self._typical = (mass, self._typical_by_full_sort(mass) if level is None else level)
        return self._typical[1]

    def _typical_by_full_sort(self, mass: float) -> float:
        """`typical` from every bin sorted by density (the definition)."""
        d = self.density()
        order = np.argsort(d)[::-1]
        cum = np.cumsum(self.counts[order]) / max(self.total, 1e-9)
        return float(d[order[min(int(np.searchsorted(cum, mass)), d.size - 1)]])

    def _typical_among_seen(self, mass: float) -> float | None:
        """`typical` from the bins the model has seen only (the others add exactly nothing to the cumulated
        mass, so the level where it reaches `mass` is among the seen bins, sorted alone). Bins of equal
        density may come in another order than the full sort's, which moves the sums by rounding only:
        the answer is the density of the group of equal densities within which the exact sum reaches
        `mass`, taken when the sums clear `mass` by MASS_MARGIN before and after that group; None (the full
        sort decides) otherwise."""
        d = self.density()
        seen = np.flatnonzero(self.counts > 0)
        seen = seen[np.argsort(d[seen])[::-1]]
        ds = d[seen]
        cum = np.cumsum(self.counts[seen]) / max(self.total, 1e-9)
        i = int(np.searchsorted(cum, mass))
        if i >= ds.size:
            return None
        group = ds == ds[i]  # (a contiguous run: ds is sorted)
        first, last = int(np.argmax(group)), ds.size - 1 - int(np.argmax(group[::-1]))
        before = cum[first - 1] if first else 0.0
        if before < mass * (1 - MASS_MARGIN) and cum[last] >= mass * (1 + MASS_MARGIN):
            return float(ds[i])
        return None


def thigh_cores(prior: PersonPrior, shape: tuple[int, int]) -> np.ndarray:
    """uint8 mask of the cores of the prior figure's thighs (THIGH_SPAN of hip → knee)."""
    out = np.zeros(shape, np.uint8)
    width = max(1, int(round(2 * THIGH_CORE * prior.height)))
    hip = prior.nodes[6]
    for knee in (7, 8):
        a = hip + THIGH_SPAN[0] * (prior.nodes[knee] - hip)
        b = hip + THIGH_SPAN[1] * (prior.nodes[knee] - hip)
        cv2.line(out, tuple(int(round(v)) for v in a), tuple(int(round(v)) for v in b), 255, width)
    return out


def as_list(prior: PersonPrior | list[PersonPrior]) -> list[PersonPrior]:
    """The figures the person may be (one, or every open hypothesis's), those with finite nodes."""
    return [p for p in ([prior] if isinstance(prior, PersonPrior) else prior) if np.isfinite(p.nodes).all()]


class LegAppearance:
    """The person's leg colours and the colours of what is at his feet, learnt frame by frame. Every
    method takes the figure the person may be, or a list of them (hypotheses still open)."""

    def __init__(self) -> None:
        self.person = ColourModel()
        self.other = ColourModel()

    def ready(self, height: float) -> bool:
        """Both models have seen enough pixels (MIN_PIXELS × height²) to be compared."""
        need = MIN_PIXELS * height * height
        return self.person.total >= need and self.other.total >= need

    def foreign(self, frame_ycc: np.ndarray, prior: PersonPrior | list[PersonPrior]) -> np.ndarray | None:
        """Bool mask of the pixels below the figures' mid-thighs (the lowest of them) whose colour is the
        other's (RATIO) in pieces larger than a foot; None when the models are not ready."""
        priors = as_list(prior)
        if frame_ycc is None or not priors or not self.ready(priors[0].height):
            return None
        rows = [p.nodes[6, 1] + CUT_FROM * max(min(p.nodes[7, 1], p.nodes[8, 1]) - p.nodes[6, 1], 0.0)
                for p in priors]
        win = window(priors, frame_ycc.shape[:2], max(rows))
        out = np.zeros(frame_ycc.shape[:2], bool)
        bins = bin_index(frame_ycc[win])
        out[win] = without_small(self.other.density()[bins] > RATIO * self.person.density()[bins],
                                 MIN_PIECE * priors[0].height ** 2)
        return out

    def learn(self, frame_ycc: np.ndarray, prior: PersonPrior | list[PersonPrior], silhouette: np.ndarray,
              others: np.ndarray) -> None:
        """Add this frame: the figures' thigh cores (where all agree) inside the silhouette, and the other
        foreground below the (lowest) hip in pieces larger than a foot, one pixel in from its edges (edge
        pixels mix with the background)."""
        priors = as_list(prior)
        if frame_ycc is None or not priors:
            return
        core = silhouette.view(np.uint8) if silhouette.dtype == bool else (silhouette > 0).view(np.uint8)
        for p in priors:  # where every figure has a thigh
            core = cv2.bitwise_and(core, thigh_cores(p, silhouette.shape))
        at = np.flatnonzero(core)  # the core's pixels, in the order of boolean indexing
        win = window(priors, others.shape, max(p.nodes[6, 1] for p in priors))
        # pieces larger than a foot only: a shoe or a hand the region left out is the person's own
        other = without_small(others[win], MIN_PIECE * priors[0].height ** 2)
        other = cv2.erode(other.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        if at.size:
            self.person.add(bin_index(frame_ycc.reshape(-1, frame_ycc.shape[-1])[at]))
        if not other.any() or self.person.total < MIN_PIXELS * priors[0].height ** 2:
            return
        bins = bin_index(frame_ycc[win][other])
        # a piece of the legs cut off by a poor prediction is no sample of the other: its colours are the
        # person's own, so only colours untypical of the person are learnt
        bins = bins[self.person.density()[bins] < self.person.typical()]
        if bins.size:
            self.other.add(bins)
