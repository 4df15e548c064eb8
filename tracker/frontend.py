"""The image front end of one frame: silhouette → distance → skeleton → σ → potential field(s).

`FrontEnd.process` returns one `FrontEndResult` per frame; the tracker and the recorders consume it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from . import potential as pot
from . import skeleton as skel
from .camera_shake import frame_shift, shifted
from .leg_appearance import LegAppearance
from .person_identity import PersonPrior, body_region
from .silhouette import SilhouetteParams, as_gray, gain_medians, segment_all

FIELDS = ("gaussian", "squared")


@dataclass(frozen=True)
class FrontEndParams:
    """Front-end settings: silhouette extraction, skeleton significance K, which potential fields."""

    silhouette: SilhouetteParams = field(default_factory=SilhouetteParams)
    k: float = 0.5
    fields: tuple[str, ...] = ("gaussian",)
    tolerance: float = 1e-6  # Eq. 3.4 is exact to this absolute error
    stabilise: bool = True  # undo camera shake: move each frame back onto the background (camera_shake)
    colour_cut: bool = True  # cut what touches the legs by colour (leg_appearance; colour frames only)

    def __post_init__(self) -> None:
        unknown = set(self.fields) - set(FIELDS)
        if unknown or not self.fields:
            raise ValueError(f"potential fields must be among {FIELDS}, got {self.fields}")


@dataclass
class FrontEndResult:
    """Every product of the front end for one frame (images are H×W arrays)."""

    difference: np.ndarray  # uint8 colour-aware difference to the background
    threshold: float
    silhouette: np.ndarray  # bool
    distance: np.ndarray  # float32 quasi-Euclidean distance to the background
    skeleton: np.ndarray  # bool
    sigma: np.ndarray  # float32, σ_k at skeleton points, 0 elsewhere
    potential: np.ndarray | None  # float32, Eq. 3.4 (Gaussian)
    potential_squared: np.ndarray | None  # float32, Eq. 3.3 (squared distance)
    others: np.ndarray | None = None  # bool: foreground that is not the person (other blobs, cut pieces)
    # Camera shake: the frame's shift (px) against the background, and the frame moved back onto the
    # background (None when it did not move); every product above is in the background's coordinates.
    shift: np.ndarray = field(default_factory=lambda: np.zeros(2))
    aligned: np.ndarray | None = None
    ycc: np.ndarray | None = None  # the frame (aligned, if it moved) in YCrCb; None for gray frames
    gray: np.ndarray | None = None  # the frame in grayscale when the shake check made it (it did not move)

    @property
    def has_person(self) -> bool:
        return bool(self.silhouette.any())

    def field(self, kind: str) -> np.ndarray:
        """The potential field of the given kind ("gaussian" or "squared")."""
        value = self.potential if kind == "gaussian" else self.potential_squared
        if value is None:
            raise ValueError(f"the {kind} potential was not computed (FrontEndParams.fields)")
        return value


class FrontEnd:
    """Runs the front end against one background image, frame after frame: the person is kept by identity
    (`person_identity`: the prior figure's region, else the previous person mask)."""

    def __init__(self, background: np.ndarray, params: FrontEndParams = FrontEndParams()) -> None:
        self.background = background
        self.params = params
        self.background_ycc = cv2.cvtColor(background, cv2.COLOR_BGR2YCrCb) if background.ndim == 3 else None
        self.previous: np.ndarray | None = None  # uint8 person mask of the previous frame
        self.background_gray = as_gray(background).astype(np.float32)
        self.background_half = cv2.pyrDown(self.background_gray)  # the shake check's half resolution
        self.background_medians = gain_medians(background)  # what the gain compensation compares with
        self.legs = LegAppearance()
        self.last_prior: PersonPrior | list[PersonPrior] | None = None  # the last the colour cut followed

    def process(self, frame: np.ndarray,
                prior: PersonPrior | list[PersonPrior] | None = None) -> FrontEndResult:
        """All front-end products of one frame (prior: the person's figure in the previous frame, or the
        figures of every hypothesis still open: the person may be where any of them says)."""
        p = self.params
        region = None
        for one in [prior] if isinstance(prior, PersonPrior) else (prior or []):
            mask = body_region(one, frame.shape[:2])
            region = mask if region is None else cv2.bitwise_or(region, mask)
        shift = np.zeros(2)
        # the frame's YCrCb, converted once: the colour cut and (when the gain leaves the frame alone) the
        # difference use it
        ycc = cv2.cvtColor(frame, cv2.COLOR_BGR2YCrCb) if frame.ndim == 3 else None
        alone = None  # segment_all of the frame by itself, when it was needed to place the person
        gray = None
        if p.stabilise:
            person = self.previous
            if person is None:  # no last place (first frame, after a loss): this frame's own silhouette
                alone = segment_all(frame, self.background, p.silhouette, self.background_ycc, frame_ycc=ycc,
                                    background_medians=self.background_medians)
                person = alone[1].astype(np.uint8)
            gray = as_gray(frame)
            shift = frame_shift(gray, self.background_gray, person, self.background_half)
        aligned = shifted(frame, -shift) if shift.any() else None
        if aligned is not None:
            frame, gray = aligned, None
            ycc = cv2.cvtColor(frame, cv2.COLOR_BGR2YCrCb) if frame.ndim == 3 else None
            alone = None
        cut_ycc = ycc if p.colour_cut else None
        # without a figure this frame (after a poor fit) the colour cut keeps the last figure's rows: hip
        # and knees barely move up or down in a side view
        rows = prior or (self.last_prior if self.previous is not None else None)
        exclude = None if rows is None or cut_ycc is None else self.legs.foreign(cut_ycc, rows)
        self.last_prior = rows
        if alone is not None and region is None and exclude is None:  # the same call as above
            diff, sil, t, others = alone
        else:
            diff, sil, t, others = segment_all(frame, self.background, p.silhouette, self.background_ycc,
                                               region, self.previous, exclude, ycc, self.background_medians)
        if isinstance(prior, PersonPrior) and cut_ycc is not None:  # colours are learnt from one sure figure
            self.legs.learn(cut_ycc, prior, sil, others)
        self.previous = sil.astype(np.uint8) if sil.any() else None
        dist = skel.quasi_euclidean_distance(sil)
        sk = skel.skeleton(dist, p.k)
        sigma = pot.sigma_field(sk, dist)
        gauss = pot.potential_gaussian(sk, sigma, p.tolerance) if "gaussian" in p.fields else None
        squared = pot.potential_squared(sk) if "squared" in p.fields else None
        return FrontEndResult(diff, t, sil, dist, sk, sigma, gauss, squared, others, shift, aligned, ycc,
                              gray)
