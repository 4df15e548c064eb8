"""The person's own stick lengths, measured on the first second's confident fits, instead of Winter's
average proportions (the dog-walker's shanks are ~0.8 of Winter's, his trunk ~1.15): held at the wrong
lengths, the ±tolerance and the length cost keep the fit's sticks wrong.

Each confident fit of the calibration stretch is re-fitted where it lies (every node but the matched
head within a few px) with the lengths free to ±MEASURE_TOLERANCE and no length cost. From the re-fits:
* shanks: knee to ankle where the knee is bent, a corner the image shows (a straight knee may lie
  anywhere on the leg's line);
* neck, trunk and thighs: their sum, head centre → neck base → hip → knee, split at Winter's ratios.
  The skeleton forks at the crotch, below the hip, and the fit's hip slides along the trunk, lengthening
  the trunk by what it takes from the thigh; the neck base sits on the straight line of neck and trunk
  and slides too, trading the neck for the trunk. From the matched head the sum stays; the splits are
  unseen. (Summed from the neck base, the chain took the neck base's slide: 3–6 % long on noisy scenes.)
* arms: Winter's fractions × height (arms hide).
Rendered scenes (140 34-frame rows, seeds 0–9): the chain within 1.2 % of the truth on average (at most
3.6 %; from the neck base 2.0 %, 5.5 %), shanks 6 % short (at most 15 %: the fits' ankles sit where the
shank's skeleton meets the foot's, above the joint; length_cost leaves the shanks free). The dog-walker
clip: the chain 5 % short of the annotation (Winter's × the height: 2 % long), shanks 40 % long (its
fitted knees sit ~3.5 px above the annotated ones).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import body, figure
from .dp import Constraints, SearchArea, solve

MEASURE_TOLERANCE = 0.35  # re-fit lengths within this fraction of the held ones (people differ ~30 %)
MEASURE_RADIUS = 0.03  # × height: a re-fitted node stays this near the tracked one (a frame's typical move)
KNEE_CORNER_DEG = 20.0  # a knee bent at least this much is a corner of the silhouette's skeleton
MIN_SAMPLES = 3  # fewer measurements than this of a length: Winter's fraction stays
NECK, TRUNK, THIGHS, SHANKS = 0, 5, (6, 7), (8, 9)  # stick indices (figure.STICKS order)
LEGS = ((7, 9), (8, 10))  # (knee, ankle) nodes


def refit_free_lengths(potential: np.ndarray, nodes: np.ndarray, lengths: np.ndarray, direction: int,
                       height: float, spacing: float) -> np.ndarray | None:
    """The best figure near the tracked one (every node but the matched head within MEASURE_RADIUS ×
    height, at 1 px) with every length free to ±MEASURE_TOLERANCE, within anatomy; None if infeasible."""
    r = max(1, int(np.ceil(MEASURE_RADIUS * height)))
    areas = [SearchArea.around(nodes[0], 0, 1.0)] + [SearchArea.around(p, r, 1.0) for p in nodes[1:]]
    tol = MEASURE_TOLERANCE
    cons = Constraints(np.stack([lengths * (1 - tol), lengths * (1 + tol)], axis=1), body.ANGLE_RANGES,
                       direction, spacing, nominal=lengths)
    fit = solve(potential, areas, cons)
    return fit.nodes if np.isfinite(fit.energy) else None


def measured_lengths(figures: Sequence[np.ndarray], height: float, direction: int) -> np.ndarray:
    """Held stick lengths (10,) from re-fitted figures (n, 11, 2) of one person (module docstring)."""
    out = body.stick_lengths_for_height(height)
    if len(figures) == 0:
        return out
    nodes = np.asarray(figures, dtype=float)
    sticks = figure.stick_lengths(nodes)  # (n, 10)
    knee_flex = figure.clinical_angles(figure.angles_from_nodes(nodes, direction))[:, [1, 3]]
    chain = (sticks[:, NECK, None] + sticks[:, TRUNK, None] + sticks[:, THIGHS]).ravel()
    if chain.size >= MIN_SAMPLES:
        winter = body.STICK_FRACTIONS
        scale = float(np.median(chain)) / float(winter[NECK] + winter[TRUNK] + winter[THIGHS[0]]) / height
        out[[NECK, TRUNK, *THIGHS]] = winter[[NECK, TRUNK, *THIGHS]] * scale * height
    shank = sticks[:, SHANKS][knee_flex >= KNEE_CORNER_DEG]
    if shank.size >= MIN_SAMPLES:
        out[list(SHANKS)] = float(np.median(shank))
    return out
