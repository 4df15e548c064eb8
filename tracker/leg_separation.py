"""Two legs on one limb: found, and one leg re-fitted onto the limb the silhouette shows beside it.

The tree DP scores each leg on its own, so both legs may lie on the one limb that shows best: when the
other's thigh is cut by a camouflage hole or its shoe is lost against the ground, nothing in the tree
wants the second leg on the second limb. Once they share one, the person's region (drawn from the
figure) cuts the other limb out of the next silhouettes, until the limbs cross again. Here the second
leg must explain what the first does not: it is fitted on the potential with the first leg's limb
raised to the maximum, and kept only when that fit is a confident one.
"""

from __future__ import annotations

import cv2
import numpy as np

from . import figure
from .dp import Constraints, DPResult, SearchArea, solve
from .leg_identity import NODE_SWAP
from .stick_energy import stick_energy

LEGS = {"a": (7, 9), "b": (8, 10)}  # knee, ankle
# Within this many thigh lengths of the hip the two thighs always overlap (as scene.legs_overlap).
HIP_CLEAR = 0.6
# Silhouette below the thighs' shared top that one leg's band leaves unexplained (× height²) before a
# second limb can show there: the two feet, which no leg band covers (0.15 × 0.04 of the height each),
# and a whole shank (0.25 × 0.05; below a hole in its thigh the lost leg shows all of it).
SECOND_LIMB_AREA = 2 * 0.15 * 0.04 + 0.25 * 0.05


def leg_samples(nodes: np.ndarray, leg: str, distance: np.ndarray,
                hip_clear: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per stick of a fitted leg (thigh, shank): its points at ≤ 1 px spacing beyond hip_clear px of the
    hip, and the band's radius at each (the local half-width, the distance to the contour, rounded up + 1)."""
    h, w = distance.shape
    out = []
    path = nodes[[6, *LEGS[leg]]]
    for p, q in zip(path[:-1], path[1:], strict=True):
        t = np.linspace(0.0, 1.0, max(2, int(np.ceil(np.linalg.norm(q - p))) + 1))
        pts = p + t[:, None] * (q - p)
        pts = pts[np.linalg.norm(pts - nodes[6], axis=1) >= hip_clear]
        xy = np.rint(pts).astype(int)
        out.append((pts, np.ceil(distance[np.clip(xy[:, 1], 0, h - 1), np.clip(xy[:, 0], 0, w - 1)]) + 1))
    return out


def leg_band(nodes: np.ndarray, leg: str, distance: np.ndarray, hip_clear: float) -> np.ndarray:
    """Bool mask of what a fitted leg explains: the silhouette within its local half-width (the distance
    to the contour) of the leg's thigh and shank, except within hip_clear px of the hip, where the two
    thighs always share their top."""
    out = np.zeros(distance.shape, np.uint8)
    for pts, r in leg_samples(nodes, leg, distance, hip_clear):
        for (x, y), radius in zip(np.rint(pts).astype(int), r.astype(int), strict=True):
            cv2.circle(out, (int(x), int(y)), int(radius), 1, -1)
    return out > 0


def may_lie_on_leg(point: np.ndarray, nodes: np.ndarray, leg: str, distance: np.ndarray,
                   hip_clear: float) -> bool:
    """Whether a point can lie in `leg_band` of a leg, without drawing it: within the band's radius (and
    2 px of rounding) of a point of the leg's sticks. False means it does not. A point farther from the
    sticks than any radius their box allows is not, without sampling them (most are)."""
    path = nodes[[6, *LEGS[leg]]]
    h, w = distance.shape
    lo = np.clip(np.floor(path.min(axis=0)).astype(int), 0, [w - 1, h - 1])  # the samples' pixels …
    hi = np.clip(np.ceil(path.max(axis=0)).astype(int), 0, [w - 1, h - 1])  # … lie in this box
    reach = np.ceil(float(distance[lo[1]:hi[1] + 1, lo[0]:hi[0] + 1].max())) + 1 + 2.0
    at = np.asarray(point, dtype=float)[None]
    nearest = min(figure.segment_distances(at, p, q)[0] for p, q in zip(path[:-1], path[1:], strict=True))
    if nearest > reach + 1e-6:
        return False
    return any(np.any(np.linalg.norm(pts - point, axis=1) <= r + 2.0)
               for pts, r in leg_samples(nodes, leg, distance, hip_clear))


def leg_mean_on(field: np.ndarray, nodes: np.ndarray, leg: str, cons: Constraints, outside: float) -> float:
    """Mean of a field along one leg's thigh and shank, sampled as the DP samples its sticks."""
    knee, ankle = LEGS[leg]
    samples, nominal = cons.samples(), np.asarray(cons.nominal, dtype=float)
    energy = sum(stick_energy(field, nodes[figure.PARENT[k]], nodes[k], samples[k - 1], outside,
                              nominal[k - 1]) for k in (knee, ankle))
    return float(energy / (nominal[knee - 1] + nominal[ankle - 1]))


def mean_leg_potential(fit: DPResult, leg: str, lengths: np.ndarray) -> float:
    """Mean potential along one leg's thigh and shank of a fit (its stick energies over their lengths)."""
    knee, ankle = LEGS[leg]
    energy = fit.stick_energy[knee - 1] + fit.stick_energy[ankle - 1]
    return float(energy / (lengths[knee - 1] + lengths[ankle - 1]))


def refit_other_leg(potential: np.ndarray, fit: DPResult, fixed: str, knee_area: SearchArea,
                    ankle_area: SearchArea, cons: Constraints, band: np.ndarray,
                    step: int) -> DPResult | None:
    """The fit with every node but the other leg's knee and ankle held, that leg searched in the given
    areas (then at 1 px around its answer) on the potential with `band` (what the held leg explains)
    raised to the maximum: the other leg must lie on something the held one does not explain. The wide
    search on the DP's "sparse" tables: of its pairs, the few a leg below the held hip can use."""
    other = "b" if fixed == "a" else "a"
    knee, ankle = LEGS[other]
    masked = np.where(band, np.float32(potential.max()), potential).astype(potential.dtype)
    fields = {knee: masked, ankle: masked}
    areas = [SearchArea.around(p, 0, 1.0) for p in fit.nodes]
    areas[knee], areas[ankle] = knee_area, ankle_area
    res = solve(potential, areas, cons, stick_potentials=fields, method="sparse")
    if not np.isfinite(res.energy):
        return None
    if step > 1:
        areas[knee] = SearchArea.around(res.nodes[knee], step - 1, 1.0)
        areas[ankle] = SearchArea.around(res.nodes[ankle], step - 1, 1.0)
        fine = solve(potential, areas, cons, stick_potentials=fields)
        res = fine if fine.energy <= res.energy else res
    return res


def share_one_limb(potential: np.ndarray, nodes: np.ndarray, cons: Constraints, distance: np.ndarray,
                   low_energy: float, bands: dict[str, np.ndarray] | None = None) -> bool:
    """Whether a figure's two legs lie on one limb: with either leg's limb taken away (`leg_band`; bands:
    each leg's, if already drawn), the other leg's mean potential is above low_energy (no confident fit
    of its own)."""
    clear = HIP_CLEAR * float(np.asarray(cons.nominal, dtype=float)[6])
    outside = float(potential.max())
    for held, other in (("a", "b"), ("b", "a")):
        band = leg_band(nodes, held, distance, clear) if bands is None else bands[held]
        masked = np.where(band, np.float32(outside), potential)
        if leg_mean_on(masked, nodes, other, cons, outside) <= low_energy:
            return False
    return True


def second_limb(potential: np.ndarray, fit: DPResult, knee_area: SearchArea, ankle_area: SearchArea,
                cons: Constraints, distance: np.ndarray, low_energy: float, step: int) -> DPResult | None:
    """For a figure whose legs share one limb: the figure with one leg held and the other re-fitted off
    it (knee and ankle searched in the given wide areas), then the held one re-fitted off that, when the
    re-fitted leg is a confident fit (mean potential at most low_energy, the tracker's own bar); the
    cheaper of the two choices of held leg. None when the silhouette shows no second limb (legs that
    really overlap)."""
    nominal = np.asarray(cons.nominal, dtype=float)
    clear = HIP_CLEAR * float(nominal[6])
    best = None
    for held, other in (("a", "b"), ("b", "a")):
        band = leg_band(fit.nodes, held, distance, clear)
        res = refit_other_leg(potential, fit, held, knee_area, ankle_area, cons, band, step)
        if res is not None and mean_leg_potential(res, other, nominal) <= low_energy \
                and (best is None or res.energy < best[0].energy):
            best = (res, other)
    if best is None:
        return None
    res, other = best
    # The held leg was fitted beside the one it shared: re-fit it, in turn, off the re-fitted one.
    again = refit_other_leg(potential, res, other, knee_area, ankle_area, cons,
                            leg_band(res.nodes, other, distance, clear), step)
    res = again if again is not None and again.energy <= res.energy else res
    final = solve(potential, [SearchArea.around(p, 0, 1.0) for p in res.nodes], cons)
    return final if np.isfinite(final.energy) else None


def explain_both_legs(potential: np.ndarray, fit: DPResult, knee_area: SearchArea, ankle_area: SearchArea,
                      cons: Constraints, distance: np.ndarray, low_energy: float, step: int) -> DPResult:
    """A start figure whose two legs lie on one limb of the silhouette, re-fitted with one leg on each
    limb (`second_limb`) and labelled a = the leading knee; kept as it is when its legs already lie on
    two limbs, or when no second limb shows."""
    if not share_one_limb(potential, fit.nodes, cons, distance, low_energy):
        return fit
    res = second_limb(potential, fit, knee_area, ankle_area, cons, distance, low_energy, step)
    if res is None:
        return fit
    if cons.direction * (res.nodes[8, 0] - res.nodes[7, 0]) > 0:  # leg b's knee leads: it is leg a
        res = solve(potential, [SearchArea.around(p, 0, 1.0) for p in res.nodes[NODE_SWAP]], cons)
    return res if np.isfinite(res.energy) else fit


def reach_step(height: float) -> float:
    """Grid step (px) of the searches anywhere in reach of the hip: 0.025 × height, at least 1 px."""
    return max(1.0, round(0.025 * height))


def reach_areas(hip: np.ndarray, nominal: np.ndarray, leg: str,
                height: float) -> tuple[SearchArea, SearchArea]:
    """Knee and ankle areas of one leg anywhere in reach of the hip (1.1 × its thigh, thigh + shank), on
    a grid of `reach_step`."""
    knee, ankle = LEGS[leg]
    reach_knee = float(nominal[knee - 1]) * 1.1
    reach_ankle = float(nominal[knee - 1] + nominal[ankle - 1]) * 1.1
    step = reach_step(height)

    def box(x0: float, x1: float, y0: float, y1: float) -> SearchArea:
        cols, rows = int((x1 - x0) // step) + 1, int((y1 - y0) // step) + 1
        return SearchArea((round(x0), round(y0)), step, (rows, cols))

    return (box(hip[0] - reach_knee, hip[0] + reach_knee, hip[1], hip[1] + reach_knee),
            box(hip[0] - reach_ankle, hip[0] + reach_ankle, hip[1] + 0.3 * reach_ankle,
                hip[1] + reach_ankle))


def refit_shared_limb(potential: np.ndarray, nodes: np.ndarray, cons: Constraints, distance: np.ndarray,
                      low_energy: float, height: float) -> np.ndarray | None:
    """A tracked figure whose two legs both lie well on one limb (each ankle on the other leg's limb,
    and `share_one_limb`) while the silhouette shows a second one: a leg whose thigh a hole cut followed
    the other onto its limb, and nothing in the tree DP wants it back. One leg re-fitted onto the second
    limb (`second_limb`, anywhere in reach of the hip). The nodes, or None when the legs do not share a
    limb or no second limb shows (legs that really overlap)."""
    nominal = np.asarray(cons.nominal, dtype=float)
    clear = HIP_CLEAR * float(nominal[6])
    bands = {}
    for held, other in (("a", "b"), ("b", "a")):  # each ankle on the other's limb: at a crossing the
        # thighs share one while the shanks are apart, each on its own
        if not may_lie_on_leg(nodes[LEGS[other][1]], nodes, held, distance, clear):
            return None  # (the band's test, without drawing it)
        bands[held] = band = leg_band(nodes, held, distance, clear)
        x, y = np.clip(np.rint(nodes[LEGS[other][1]]).astype(int), 0, np.array(band.shape[::-1]) - 1)
        if not band[y, x]:
            return None
    if not share_one_limb(potential, nodes, cons, distance, low_energy, bands):
        return None
    below = (np.arange(distance.shape[0]) > nodes[6, 1] + clear)[:, None] & (distance > 0)
    if max(int(np.sum(below & ~band)) for band in bands.values()) < SECOND_LIMB_AREA * height ** 2:
        return None  # nothing a second limb could be (the re-fits' wide search is the costly part)
    knee_area, ankle_area = reach_areas(nodes[6], nominal, "a", height)
    fit = DPResult(nodes, 0.0, np.zeros(len(nodes) - 1), [], np.zeros(0))
    res = second_limb(potential, fit, knee_area, ankle_area, cons, distance, low_energy,
                      int(reach_step(height)))
    return None if res is None else res.nodes


def hips_going_on(nodes: np.ndarray, apart: tuple, index: int, d: int) -> np.ndarray:
    """A re-fitted figure whose legs had shared one limb, labelled so that each hip angle goes on as it
    moved before the thighs met: `apart` holds the last two frames with the thighs apart, (index, hip
    flexion a, hip flexion b) each; their rates, carried on to `index`, say which thigh is which (legs
    pass at a crossing, and the one that was lost to the other's limb has moved on meanwhile). The
    figure as given when there is no such pair."""
    if len(apart) != 2 or apart[1][0] == apart[0][0]:
        return nodes
    (i0, *h0), (i1, *h1) = apart
    ahead = np.asarray(h1) + (np.asarray(h1) - np.asarray(h0)) * (index - i1) / (i1 - i0)
    hips = figure.clinical_angles(figure.angles_from_nodes(nodes, d))[[0, 2]]
    if np.abs(hips[::-1] - ahead).sum() < np.abs(hips - ahead).sum():
        return nodes[NODE_SWAP]
    return nodes


def refit_lost_leg(potential: np.ndarray, nodes: np.ndarray, lost: str, cons: Constraints,
                   distance: np.ndarray, low_energy: float, height: float) -> np.ndarray | None:
    """A tracked figure whose leg `lost` lies off the silhouette with its knee or its ankle on the other
    leg's limb (the prediction led it onto the other thigh, its shank folding across to its foot; or a
    knee predicted still bending while it straightens, its shank folded back across the gap onto the
    other foot): that leg re-fitted anywhere in reach of the hip, on the potential with the other leg's
    limb raised (`refit_other_leg`), kept only when it is a confident fit (mean potential at most
    low_energy). The nodes, or None when its knee and ankle are elsewhere or the silhouette shows no
    limb for it."""
    nominal = np.asarray(cons.nominal, dtype=float)
    held = "b" if lost == "a" else "a"
    knee, ankle = LEGS[lost]
    knee_area, ankle_area = reach_areas(nodes[6], nominal, lost, height)
    band = leg_band(nodes, held, distance, HIP_CLEAR * float(nominal[6]))
    xy = np.clip(np.rint(nodes[[knee, ankle]]).astype(int), 0, np.array(band.shape[::-1]) - 1)
    if not band[xy[:, 1], xy[:, 0]].any():  # a leg on its own limb: a poor fit there, which tracking follows
        return None
    fit = DPResult(nodes, 0.0, np.zeros(len(nodes) - 1), [], np.zeros(0))
    res = refit_other_leg(potential, fit, held, knee_area, ankle_area, cons, band, int(reach_step(height)))
    if res is None or mean_leg_potential(res, lost, nominal) > low_energy:
        return None
    return res.nodes
