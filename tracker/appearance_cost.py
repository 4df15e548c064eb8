"""A soft colour cost inside the fit: a shank lying on pixels coloured like what walks at the person's
feet (a dog inside the silhouette) costs more, by how much likelier the colour is the other's.

The colour cut (leg_appearance) removes pixels only where the other is RATIO times likelier; where a
white dog shows behind pale-blue jeans the pixels are mixtures, 2–3 times likelier, and stay. Here the
shanks get the field P + λ·f instead, f ∈ [0, 1] per pixel on the silhouette below mid-thigh (0
elsewhere): f = max(0, d_o − d_p) / (d_o + d_p + 1/N), d the two models' smoothed colour densities and
1/N the uniform one (a colour neither model has seen is no one's: f → 0). λ = s · P_outside: a shank
wholly on colour only the other has costs what a shank wholly off the silhouette costs, times the
separability s of the two models on their own training pixels (mean f over the other's minus over the
person's), so indistinguishable colours, gray video or no other at all (models not ready) give λ = 0,
and the fit is unchanged, bit for bit.

The models (leg_appearance.LegAppearance) are learnt from the tracker's own ok fits, not from the front
end's prediction (withheld through the direction trial and after every poor fit: on the dog-walker
clip the front end's models learn nothing before frame 30): the person's from the fitted thighs'
cores; the other's, once the person's is ready, from the foreground below mid-thigh near the figure
that the fitted legs (a leg's width), shoes and soles leave over, in colours untypical of the person:
a leg the fit missed still has the person's colour, a dog under a misfitted shank does not.
"""

from __future__ import annotations

import cv2
import numpy as np

from .body import ANKLE_HEIGHT
from .leg_appearance import CUT_FROM, MIN_PIXELS, LegAppearance, bin_index, thigh_cores, window
from .limb_support import LIMB_HALF_WIDTH
from .person_identity import FOOT_LENGTH, PersonPrior

LEG_BONES = ((6, 7), (7, 9), (6, 8), (8, 10))  # thighs and shanks
# The sticks that get the colour cost, by far node (dp.solve's stick_potentials keys): the shanks, which
# lie where a dog at the feet is. (The thighs too, measured on the dog-walker clip from 8 start frames:
# mean ankle error 12.4 px against 9.9 px shanks only, 10.6 px without the cost.)
COST_STICKS = (9, 10)
SLACK = 0.02  # × height: the fitted legs are widened this much before the rest counts as other
HEEL = 0.25  # of the foot's length lies behind the ankle (person_identity.body_region: the toes 0.75 ahead)
FOOT_HALF_HEIGHT = 0.04  # × height: a shoe's half-height around the ankle (as person_identity.body_region)
SOLE = 2 * ANKLE_HEIGHT  # × height: the soles' band above the silhouette's lowest row (a shoe's height)


def other_fraction(models: LegAppearance, bins: np.ndarray | None = None) -> np.ndarray:
    """f per histogram bin (all bins, or those given): how much likelier the colour is the other's."""
    d = [m.smoothed().astype(np.float64) / max(m.total, 1e-12) for m in (models.other, models.person)]
    f = np.maximum(0.0, d[0] - d[1]) / (d[0] + d[1] + 1.0 / d[0].size)
    return f if bins is None else f[bins]


def separability(models: LegAppearance, f: np.ndarray | None = None) -> float:
    """Mean f over the other model's own pixels minus mean f over the person's, in [0, 1]: 0 when the
    two colour distributions are the same, → 1 when each model's colours are its own alone (f: the
    models' other_fraction, if already computed)."""
    f = other_fraction(models) if f is None else f
    own = [float(m.counts @ f) / max(m.total, 1e-12) for m in (models.other, models.person)]
    return float(np.clip(own[0] - own[1], 0.0, 1.0))


def mid_thigh_row(nodes: np.ndarray) -> float:
    """Image row halfway down the figure's higher thigh (leg_appearance.CUT_FROM): only below it are the
    legs alone (a white shirt's hem hangs over the hip joint)."""
    return float(nodes[6, 1] + CUT_FROM * max(min(nodes[7, 1], nodes[8, 1]) - nodes[6, 1], 0.0))


def cost_box(f_bins: np.ndarray, ycc: np.ndarray, silhouette: np.ndarray,
             top: float) -> tuple[np.ndarray, tuple[slice, slice]] | None:
    """(float32 f of every silhouette pixel from row `top` down, per bin f_bins, 0 elsewhere, inside the
    bounding box of that silhouette (0 outside it), the box); None when there is no silhouette there."""
    sil = np.asarray(silhouette, bool)
    r0 = min(max(0, int(np.ceil(top))), sil.shape[0])
    x, y, w, h = cv2.boundingRect(np.ascontiguousarray(sil[r0:]).view(np.uint8))
    if w == 0:
        return None
    box = (slice(r0 + y, r0 + y + h), slice(x, x + w))
    inside = sil[box]
    out = np.zeros(inside.shape, np.float32)
    out[inside] = f_bins[bin_index(ycc[box][inside])]
    return out, box


def stick_fields(potential: np.ndarray, base: dict[int, np.ndarray] | None, f: np.ndarray,
                 strength: float, box: tuple[slice, slice] | None = None) -> dict[int, np.ndarray]:
    """stick_potentials for dp.solve: each shank's field (base's, else the potential) plus
    strength · P_outside · f, capped at P_outside (the potential's maximum, as dp.solve takes it).
    box: f is the cost field's part in that box (cost_box), 0 outside it, where the field is the source
    field + 0 (so −0 becomes +0, as adding strength · P_outside · 0 makes it), capped."""
    outside = float(potential.max())
    scale = np.float32(strength * outside)
    if box is not None and not np.isfinite(scale):  # (∞ · 0 would be NaN outside the box)
        box, f = None, _whole(f, box, potential.shape)
    out = dict(base or {})
    made: dict[int, np.ndarray] = {}  # one field per distinct base field (the DP caches by field)
    for k in COST_STICKS:
        src = out.get(k, potential)
        if id(src) not in made:
            if box is None:
                made[id(src)] = np.minimum(outside, src + scale * f).astype(np.float32)
            else:
                field = np.add(src, np.float32(0.0), dtype=np.float32)
                np.minimum(field, outside, out=field)
                field[box] = np.minimum(outside, src[box] + scale * f)
                made[id(src)] = field
        out[k] = made[id(src)]
    return out


def _whole(f: np.ndarray, box: tuple[slice, slice], shape: tuple[int, int]) -> np.ndarray:
    """A cost field's part in a box, as the whole frame's field (0 outside the box)."""
    out = np.zeros(shape, np.float32)
    out[box] = f
    return out


def pixel(p: np.ndarray) -> tuple[int, int]:
    """A point as the nearest pixel, for drawing."""
    return int(round(p[0])), int(round(p[1]))


def leftover(nodes: np.ndarray, height: float, direction: int, silhouette: np.ndarray,
             others: np.ndarray | None) -> np.ndarray:
    """Bool mask of what may be the other: the silhouette and the front end's other foreground, below
    mid-thigh and within leg_appearance.WINDOW of the figure, without the fitted legs (a leg's width +
    SLACK), the shoes (a foot length around the ankles), the soles' band (a shoe the fit missed) and the
    mask's edges (mixtures with the ground)."""
    out = np.zeros(silhouette.shape, bool)
    found = leftover_box(nodes, height, direction, silhouette, others)
    if found is not None:
        out[found[1]] = found[0]
    return out


def leftover_box(nodes: np.ndarray, height: float, direction: int, silhouette: np.ndarray,
                 others: np.ndarray | None) -> tuple[np.ndarray, tuple[slice, slice]] | None:
    """`leftover` as (bool mask, box) inside the box it can be in: the window above the soles' band, one
    pixel wider on every side inside the frame (outside it the mask is empty, so eroding the box alone
    gives what eroding the whole frame gives); None when that window is empty."""
    shape = silhouette.shape
    rows, cols = window([PersonPrior(nodes, np.zeros(len(nodes)), height, direction)], shape,
                        mid_thigh_row(nodes))
    if rows.start >= rows.stop or cols.start >= cols.stop:
        return None
    below = np.nonzero(silhouette[rows, cols].any(axis=1) if others is None else
                       (silhouette[rows, cols] | others[rows, cols]).any(axis=1))[0]
    if below.size == 0:
        return None  # no foreground in the window: nothing is left over
    # the soles: the lowest row of the foreground near the figure, a shoe's height up
    stop = max(rows.start, rows.start + int(below[-1]) - int(np.ceil(SOLE * height)))
    if stop <= rows.start:
        return None
    y0, y1 = max(rows.start - 1, 0), min(stop + 1, shape[0])
    x0, x1 = max(cols.start - 1, 0), min(cols.stop + 1, shape[1])
    box = (slice(y0, y1), slice(x0, x1))
    inner = (slice(rows.start - y0, stop - y0), slice(cols.start - x0, cols.stop - x0))
    legs = np.zeros(shape, np.uint8)  # drawn on the whole frame as before (a box would clip lines anew)
    width = max(1, int(np.ceil(2 * (LIMB_HALF_WIDTH + SLACK) * height)))
    for u, v in LEG_BONES:
        cv2.line(legs, pixel(nodes[u]), pixel(nodes[v]), 1, width)
    foot = np.array([direction * FOOT_LENGTH * height, 0.0])
    for ankle in (9, 10):  # the shoes, heel to toe (the person's own, though never seen on the thighs)
        cv2.line(legs, pixel(nodes[ankle] - HEEL * foot), pixel(nodes[ankle] + (1 - HEEL) * foot), 1,
                 max(1, int(np.ceil(2 * (FOOT_HALF_HEIGHT + SLACK) * height))))
    rest = np.zeros((y1 - y0, x1 - x0), np.uint8)
    mask = silhouette[box] if others is None else silhouette[box] | others[box]
    rest[inner] = mask[inner] & (legs[box][inner] == 0)
    return cv2.erode(rest, np.ones((3, 3), np.uint8)) > 0, box


class AppearanceCost:
    """Colour models of one tracking hypothesis and the shanks' cost fields they give."""

    def __init__(self) -> None:
        self.models = LegAppearance()
        self.was_ready = False  # the models have been ready once
        self._fraction: tuple | None = None  # ((counts it was computed from), other_fraction, separability)

    def ready(self, height: float) -> bool:
        """Both models are, or once were, ready (leg_appearance: MIN_PIXELS × height² pixels as of their
        last frames). Once ready they stay so: their decay forgets old frames, scaling every count
        alike, and leaves the colour densities as they are; a misfitted shank lying on the other, which
        stops its learning, must not switch its cost off."""
        self.was_ready = self.was_ready or self.models.ready(height)
        return self.was_ready

    def strength(self, height: float) -> float:
        """λ / P_outside: the models' separability once both are ready, else 0."""
        return self.fraction()[1] if self.ready(height) else 0.0

    def fraction(self) -> tuple[np.ndarray, float]:
        """(other_fraction, separability) of the models as they are: computed once per state of their
        counts (each add replaces a model's counts array), not in every hypothesis's every fit."""
        key = (self.models.other.counts, self.models.person.counts)
        cached = self._fraction
        if cached is None or cached[0][0] is not key[0] or cached[0][1] is not key[1]:
            f = other_fraction(self.models)
            cached = self._fraction = (key, f, separability(self.models, f))
        return cached[1], cached[2]

    def stick_potentials(self, potential: np.ndarray, base: dict[int, np.ndarray] | None,
                         ycc: np.ndarray | None, silhouette: np.ndarray, predicted: np.ndarray,
                         height: float) -> dict[int, np.ndarray] | None:
        """The shanks' fields for this frame (base: fields already given to some sticks); base itself
        when there is no colour cost (gray frames, models not ready or not separable)."""
        strength = 0.0 if ycc is None else self.strength(height)
        if not strength > 0:
            return base
        found = cost_box(self.fraction()[0], ycc, silhouette, mid_thigh_row(predicted))
        f, box = found if found is not None else (np.zeros((0, 0), np.float32), (slice(0, 0), slice(0, 0)))
        return stick_fields(potential, base, f, strength, box)

    def learn(self, ycc: np.ndarray | None, nodes: np.ndarray, height: float, direction: int,
              silhouette: np.ndarray, others: np.ndarray | None) -> None:
        """Add a fitted figure's frame: its thighs' cores as the person's colours; once the person's model
        is ready, the leftover's colours untypical of the person as the other's."""
        if ycc is None or not np.isfinite(nodes).all():
            return
        cores = thigh_cores(PersonPrior(nodes, np.zeros(len(nodes)), height, direction), silhouette.shape)
        x, y, w, h = cv2.boundingRect(cores)  # the cores' pixels in the silhouette (counted: in any order)
        core = (cores[y:y + h, x:x + w] > 0) & (silhouette[y:y + h, x:x + w] != 0)
        person = self.models.person
        if core.any():
            person.add(bin_index(ycc[y:y + h, x:x + w][core]))
        if person.total < MIN_PIXELS * height * height:
            return  # (as leg_appearance: what is typical of the person needs a model of the person)
        found = leftover_box(nodes, height, direction, silhouette, others)
        if found is None or not found[0].any():
            return  # nothing left over: the other's model stays as it is (the person's density is not needed)
        bins = bin_index(ycc[found[1]][found[0]])
        bins = bins[person.density()[bins] < person.typical()]
        if bins.size:
            self.models.other.add(bins)
