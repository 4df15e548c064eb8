"""Frame-to-frame stick-figure tracking: head by template matching, angles by a predictor (the paper's
adaptive LMS, or the last angles: TrackerParams.predictor), search areas around the predicted nodes,
exact DP, and a status for every frame.

Per frame: the front end gives the potential; the head is matched near its constant-velocity prediction;
the predictor's angles, the held stick lengths and the matched head give the predicted figure; every
node is searched in an area around its predicted position (coarse, then refined at 1 px), with a soft
cost for leaving the prediction; the fitted angles feed the predictor. Search radii follow the person's
measured height. The legs are then re-fitted jointly with a cost for both knees on one spot, and at a
crossing two leg labellings are tracked until the next frames decide (see `Tracker`): this is what
keeps left and right apart. A frame with no person is `lost`; the tracker re-starts by itself when the
person returns.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np

from . import body, figure
from .appearance_cost import AppearanceCost
from .dp import Constraints, DPResult, SearchArea, descendants, solve, solve_subtrees
from .frontend import FrontEnd, FrontEndParams, FrontEndResult
from .gait_plausibility import shank_orientation_costs, with_ankle_rise
from .head import HeadTracker
from .leg_continuity import continuity, exchange_frame, fork_frame
from .leg_identity import ANGLE_SWAP, NODE_SWAP, swap_result_legs
from .leg_separation import hips_going_on, leg_mean_on, refit_lost_leg, refit_shared_limb
from .length_cost import HELD_STICKS, with_length_costs
from .limb_support import shank_potentials
from .person_identity import PersonPrior
from .person_lengths import measured_lengths, refit_free_lengths
from .predictor import make_predictor
from .silhouette import as_gray
from .start import extent, fit_start
from .stick_energy import pair_rtol
from .walking_direction import direction_from_motion

STATUSES = ("ok", "low_confidence", "lost")
# Search radius of every node as a fraction of body height: the head is matched, the trunk moves
# little between frames, wrists and ankles the most.
SEARCH_RADIUS = np.array([0.0, 0.02, 0.035, 0.035, 0.05, 0.05, 0.025, 0.035, 0.035, 0.05, 0.05])
LEG_ANGLES = {"a": (6, 8), "b": (7, 9)}  # α indices of each leg's thigh and shank
LEG_NODES = {"a": (7, 9), "b": (8, 10)}
ARM_ANGLES = {"a": (1, 3), "b": (2, 4)}
PRIOR_RADII = 1.0  # a node of the person is within this many search radii of its constant-velocity prediction


@dataclass(frozen=True)
class TrackerParams:
    """Every setting of the tracker; the defaults serve a walking adult seen from the side."""

    front: FrontEndParams = field(default_factory=FrontEndParams)
    field: str = "gaussian"  # which potential the DP minimises: "gaussian" (Eq. 3.4) or "squared" (3.3)
    # The angles' predictor: "none" (the last figure's angles), "adaptive" (the paper's LMS), "fixed"
    # (a = 2, −1). Not the paper's by default: over 110 rendered rows (tools/accuracy.py, seeds 0–9) the
    # LMS extrapolated misfits into the next search (227 swapped frames, 72 rows meeting the targets,
    # against 44 and 88 with none), and the dog-walker clip from 9 start frames fits better without it
    predictor: str = "none"
    search_scale: float = 1.0  # multiplies SEARCH_RADIUS
    poor_fit_widening: float = 1.5  # search areas grow by this after a low-confidence frame
    length_tolerance: float = 0.1  # sticks may differ this much from the held lengths …
    # … and, with length_cost > 0, at a cost per px of length_cost × low_energy (tracker/length_cost.py;
    # every stick but the shanks): the held lengths then place the joints the skeleton cannot (the hip
    # above its fork, a straight knee). Over 110 rendered rows (tools/accuracy.py, seeds 0–9) 88 → 104
    # rows meeting the targets, 2 → 1 swaps, mean MAE 3.98 → 3.82° (the clean rows' hip-fork bias
    # gone); the dog-walker clip from 9 starts: knees 5.3 → 4.9 px, ankles 6.1 → 5.0 px. Off by default:
    # tracked from its first frame the clip's legs exchange identity at its first crossing (knees 4.1 →
    # 6.0 px, ankles 5.0 → 6.5 px; test_real_clip's test_each_leg_keeps_its_identity fails)
    length_cost: float = 0.0
    calibration_s: float = 1.0  # the person's height is the tallest silhouette over this first stretch
    # … and, when on, the held stick lengths are then measured on that stretch's confident fits
    # (tracker/person_lengths.py) instead of Winter's fractions × the height. Off by default: with the
    # length cost rendered as good (103 rows, 2 swaps, 3.79°), but on the dog-walker clip the measured
    # head → knee chain came out 5 % short of the annotation (Winter's 2 % long) and the knees fit worse
    # (5.9 px from 9 starts, 4.9 at Winter's)
    person_lengths: bool = False
    spacing: float = 1.5  # px between energy samples along a stick
    prior_weight: float = 0.02  # cost at the search-area edge of leaving the prediction, × mean stick length
    merge_fraction: float = 0.03  # legs closer than this × height at knees and ankles have merged
    exclusion_weight: float = 4.0  # cost of both knees on one spot, × thigh length
    angle_window: float = 30.0  # degrees each angle may move from its prediction in one frame
    crossing_deg: tuple[float, float] = (12.0, 20.0)  # thighs this close are crossing, this far apart again
    settle_s: float = 0.1  # after a crossing, both leg labellings are tracked this much longer …
    max_fork_s: float = 0.6  # … but no longer than this in all
    direction_trial_s: float = 1.0  # both walking directions are tracked this long, the better one kept …
    direction_settled_s: float = 0.5  # … but the loser only this long (about a step) if the other led
    # over all its second half
    low_energy: float = 0.3  # mean potential along the sticks above which a fit is low_confidence
    low_head_score: float = 0.4
    min_height_fraction: float = 0.5  # a silhouette shorter than this × the person's height is not the person
    # legs kept to walking (limb_support, gait_plausibility): shanks off foreground thicker than a leg,
    # no flat shank, no ankle above walking's rise. Measured with tools/accuracy.py (seeds 0–4) and
    # tools/real_clip_starts.py: better on both (rendered rows, swaps, MAE; the clip's knees off the dog)
    leg_plausibility: bool = True
    appearance_cost: bool = True  # shanks on the colours of what is at the feet cost more (appearance_cost)

    def __post_init__(self) -> None:
        if self.field not in ("gaussian", "squared"):
            raise ValueError(f"field must be 'gaussian' or 'squared', got {self.field!r}")
        if self.field not in self.front.fields:
            object.__setattr__(self, "front", dataclasses.replace(self.front, fields=(*self.front.fields,
                                                                                      self.field)))


@dataclass
class FrameResult:
    """Everything the tracker knows about one frame; the recorders log it."""

    index: int
    time_s: float
    status: str
    front: FrontEndResult
    nodes: np.ndarray  # (11, 2) fitted, NaN when lost
    alpha: np.ndarray  # (10,) fitted angles (degrees)
    clinical: np.ndarray  # (5,) hip/knee flexion a, b and trunk tilt
    energy: float
    stick_energy: np.ndarray  # (10,)
    direction: int
    predicted: np.ndarray | None = None  # (11, 2) predicted figure
    alpha_predicted: np.ndarray | None = None
    areas: list[SearchArea] | None = None  # search areas of the coarse DP
    tables: list[np.ndarray] | None = None  # its per-node cost tables
    head_score: float = float("nan")
    lengths: np.ndarray | None = None  # (10,) stick lengths held for this frame
    flags: dict[str, bool] = field(default_factory=dict)
    radii: np.ndarray | None = None  # (11,) search radii of the prediction's prior (px)
    prior_weight: float = 0.0  # its cost at one radius from the prediction

    @property
    def vector(self) -> np.ndarray:
        """The paper's figure vector S of the fitted figure."""
        return figure.figure_vector(self.nodes, self.direction)


def nan_result(index: int, time_s: float, front: FrontEndResult, d: int, status: str = "lost") -> FrameResult:
    """A frame without a figure."""
    nan2 = np.full((figure.N_NODES, 2), np.nan)
    return FrameResult(index, time_s, status, front, nan2, np.full(figure.N_STICKS, np.nan),
                       np.full(5, np.nan), float("nan"), np.full(figure.N_STICKS, np.nan), d)


def direction_from_nodes(nodes: np.ndarray) -> int:
    """Walking direction that makes a given figure's joint angles plausible (knees bend backward)."""
    def violations(d: int) -> float:
        alpha = figure.angles_from_nodes(nodes, d)
        lo, hi = body.ANGLE_RANGES.T
        return float(np.sum(np.maximum(lo - alpha, 0) + np.maximum(alpha - hi, 0)))

    return 1 if violations(1) <= violations(-1) else -1


def hidden_arms(nodes: np.ndarray, front: FrontEndResult) -> dict[str, bool]:
    """An arm is hidden when its elbow and wrist lie within the trunk's half-width of the trunk line."""
    neck, hip = nodes[1], nodes[6]
    axis = hip - neck
    length = float(np.hypot(*axis)) or 1.0
    mid = np.round((neck + hip) / 2).astype(int)
    h, w = front.distance.shape
    half = float(front.distance[np.clip(mid[1], 0, h - 1), np.clip(mid[0], 0, w - 1)])

    def off_axis(p: np.ndarray) -> float:
        v = p - neck
        return abs(float(axis[0] * v[1] - axis[1] * v[0])) / length

    return {f"arm_{s}_hidden": bool(off_axis(nodes[e]) < half and off_axis(nodes[wr]) < half)
            for s, e, wr in (("a", 2, 4), ("b", 3, 5))}


def leg_gap(nodes: np.ndarray) -> float:
    """Mean distance between the two legs' knees and ankles."""
    return float(np.mean(np.linalg.norm(nodes[[7, 9]] - nodes[[8, 10]], axis=1)))


def prior_costs(areas: list[SearchArea], predicted: np.ndarray, radii: np.ndarray, weight: float) -> list:
    """Per-node cost of each candidate: weight × (distance to the prediction / search radius)²."""
    predicted = np.asarray(predicted, dtype=np.float64)
    if len(areas) != len(predicted) or len(areas) != len(radii):
        raise ValueError("one area, prediction and radius per node")
    # The squared offsets along each axis of every area in one pass (the grids' columns, then rows).
    cols = [a.shape[1] for a in areas]
    rows = [a.shape[0] for a in areas]
    dx = np.concatenate([a.xs() for a in areas]) - np.repeat(predicted[:, 0], cols)
    dy = np.concatenate([a.ys() for a in areas]) - np.repeat(predicted[:, 1], rows)
    dx *= dx
    dy *= dy
    costs = []
    cx = cy = 0
    for c, r, radius in zip(cols, rows, radii, strict=True):
        d2 = dy[cy:cy + r, None] + dx[None, cx:cx + c]  # = ((pts − p)²).sum(axis=1) on the grid, bit for bit
        costs.append(weight * d2 / max(radius, 1.0) ** 2)
        cx, cy = cx + c, cy + r
    return costs


class FigureTracker:
    """Tracks one person walking in one direction (given, or that of the init figure); `step` takes a
    frame and returns the results that are final."""

    def __init__(self, background: np.ndarray, fps: float, params: TrackerParams = TrackerParams(),
                 init_nodes: np.ndarray | None = None, direction: int | None = None) -> None:
        self.params = params
        self.fps = float(fps)
        self.front = FrontEnd(background, params.front)
        self.init_nodes = None if init_nodes is None else np.asarray(init_nodes, dtype=float)
        self.fixed_direction = direction
        self.predictor = make_predictor(params.predictor)
        self.appearance = AppearanceCost()  # colour models of this hypothesis, kept across restarts
        self.index = 0
        self._reset()

    def _reset(self) -> None:
        self.started = False
        self.d = self.fixed_direction or 1
        self.height = float("nan")
        self.start_height = float("nan")  # the height the first figure was fitted with
        self.lengths = np.zeros(figure.N_STICKS)
        self.frames_seen = 0
        self.calibrating = True
        self.measured: list[np.ndarray] = []  # re-fitted figures of the calibration stretch (person_lengths)
        self.init_given = False
        self.predictor.reset()
        self.head: HeadTracker | None = None
        self.heads: list[np.ndarray] = []
        self.last: FrameResult | None = None
        self.before_last: np.ndarray | None = None  # nodes of the result before self.last
        self._before_update = None  # (predictor, angles, valid) of the last update, for swapped_copy
        self.crossing = False  # the thighs are crossing (their hip angles within crossing_deg[0])
        self.event: str | None = None  # "crossing" or "apart" on the frame that changed it
        self.thighs_apart: tuple = ()  # (index, hip flexion a, b) of the last two frames with thighs apart

    # --- model ---------------------------------------------------------------------------------
    def _constraints(self, alpha_hat: np.ndarray | None = None) -> Constraints:
        """Lengths near the held ones; anatomical angle ranges, narrowed to a window around the
        predicted angles when given (a leg cannot swap its knee bend for the other's in one frame)."""
        tol = self.params.length_tolerance
        lo, hi = self.lengths * (1 - tol), self.lengths * (1 + tol)
        angles = body.ANGLE_RANGES.copy()
        if alpha_hat is not None:
            window = self.params.angle_window
            if self.last is not None and self.last.status != "ok":
                window *= self.params.poor_fit_widening
            angles[:, 0] = np.maximum(angles[:, 0], np.minimum(alpha_hat - window, angles[:, 1]))
            angles[:, 1] = np.minimum(angles[:, 1], np.maximum(alpha_hat + window, angles[:, 0]))
        return Constraints(np.stack([lo, hi], axis=1), angles, self.d, self.params.spacing,
                           nominal=self.lengths)

    def _set_height(self, height: float) -> None:
        """Hold the stick lengths of a person of this standing height."""
        self.height = float(height)
        self.lengths = body.stick_lengths_for_height(self.height)

    def _calibrate(self, silhouette_height: int) -> bool:
        """While calibrating, the person's height is the tallest silhouette so far (mid-stance is tallest).
        True when it grew beyond the length tolerance: the first figure stood on an incomplete silhouette
        (a head before a background of its colour), so it is fitted afresh."""
        self.frames_seen += 1
        was, self.calibrating = self.calibrating, self.frames_seen <= max(1, round(self.params.calibration_s
                                                                                   * self.fps))
        if self.calibrating and not self.init_given and silhouette_height > self.height:
            self._set_height(silhouette_height)
            self.measured = []  # (Winter's lengths of the new height until the stretch ends)
            return silhouette_height > self.start_height * (1 + self.params.length_tolerance)
        if was and not self.calibrating and self.measured:
            self.lengths = measured_lengths(self.measured, self.height, self.d)
            self.measured = []
        return False

    def _measure(self, potential: np.ndarray, nodes: np.ndarray) -> None:
        """While calibrating (person_lengths on, no init figure): keep this confident fit re-fitted with
        its lengths free, for measured_lengths at the stretch's end."""
        if self.params.person_lengths and self.calibrating and not self.init_given:
            refit = refit_free_lengths(potential, nodes, self.lengths, self.d, self.height,
                                       self.params.spacing)
            if refit is not None:
                self.measured.append(refit)

    def _status(self, fit: DPResult, head_score: float) -> str:
        if not np.isfinite(fit.energy):
            return "low_confidence"
        mean_p = float(np.sum(fit.stick_energy)) / max(1e-9, float(self.lengths.sum()))
        if self.params.field == "gaussian" and mean_p > self.params.low_energy:
            return "low_confidence"
        if np.isfinite(head_score) and head_score < self.params.low_head_score:
            return "low_confidence"
        return "ok"

    # --- start ---------------------------------------------------------------------------------
    def _start(self, front: FrontEndResult, gray: np.ndarray) -> tuple[DPResult, list[SearchArea]]:
        """First figure: from the init file, or the automatic wide search (both directions unless fixed)."""
        potential = front.field(self.params.field)
        self.init_given = self.init_nodes is not None
        if self.init_nodes is not None:
            self.d = self.fixed_direction or direction_from_nodes(self.init_nodes)
            self.lengths = figure.stick_lengths(self.init_nodes)
            self.height = body.height_from_lengths(self.lengths)
            areas = [SearchArea.around(n, 2, 1.0) for n in self.init_nodes]
            areas[0] = SearchArea.around(self.init_nodes[0], 0, 1.0)
            fit = solve(potential, areas, self._constraints())
            self.init_nodes = None
        else:
            best = None
            for d in ((self.fixed_direction,) if self.fixed_direction else (1, -1)):
                fit, height, areas = fit_start(potential, front.silhouette, front.distance, d,
                                               spacing=self.params.spacing,
                                               low_energy=self.params.low_energy
                                               if self.params.field == "gaussian" else None)
                if best is None or fit.energy < best[0].energy:
                    best = (fit, height, areas, d)
            fit, height, areas, self.d = best
            self._set_height(height)
        self.start_height = self.height
        self.head = HeadTracker(body.HEAD_RADIUS * self.height)
        self.started = bool(np.isfinite(fit.energy))
        if self.started:
            self.head.init(gray, fit.nodes[0])
        return fit, areas

    # --- tracking ------------------------------------------------------------------------------
    def _predict(self, gray: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """(predicted nodes, predicted angles, head score) for the current frame."""
        velocity = self.heads[-1] - self.heads[-2] if len(self.heads) > 1 else np.zeros(2)
        guess = self.heads[-1] + velocity
        radius = max(3.0, 0.05 * self.height)
        head, score = self.head.locate(gray, guess, int(np.ceil(radius)))
        if score < self.params.low_head_score:
            head = guess
        alpha_hat = self.predictor.predict()
        if self.params.leg_plausibility:  # a figure anatomy allows: the LMS can overshoot the ranges
            alpha_hat = np.clip(alpha_hat, *body.ANGLE_RANGES.T)
        return figure.nodes_from_angles(head, alpha_hat, self.lengths, self.d), alpha_hat, score

    def _radii(self) -> np.ndarray:
        """Search radius per node: a fraction of the height, widened after a poor fit."""
        scale = self.params.search_scale
        if self.last is not None and self.last.status != "ok":
            scale *= self.params.poor_fit_widening
        return np.maximum(1.0, SEARCH_RADIUS * scale * self.height)

    def _fit(self, potential: np.ndarray, predicted: np.ndarray, alpha_hat: np.ndarray,
             tables: dict) -> tuple[DPResult, list[SearchArea], Constraints]:
        """Coarse DP around the prediction, refined at 1 px around its answer (tables: the frame's stick
        cache, see `step`)."""
        radii = self._radii()
        step = 2.0 if radii.max() > 6 else 1.0
        areas = [SearchArea.around(predicted[0], 1, 1.0)]
        areas += [SearchArea.around(p, int(np.ceil(r / step)), step)
                  for p, r in zip(predicted[1:], radii[1:], strict=True)]
        weight = self.params.prior_weight * float(self.lengths.mean())
        cons = self._constraints(alpha_hat)
        unary = self._plausible(prior_costs(areas, predicted, radii, weight), areas, predicted)
        # the retry below searches the same areas: same stick tables
        fit = solve(potential, areas, cons, unary=unary, **self._costs(areas), stick_cache=tables)
        if not np.isfinite(fit.energy):  # the prediction was off: anatomy alone bounds the angles
            cons = self._constraints()
            fit = solve(potential, areas, cons, unary=unary, **self._costs(areas), stick_cache=tables)
        if np.isfinite(fit.energy) and step > 1:
            fine = [SearchArea.around(n, int(step) - 1, 1.0) for n in fit.nodes]
            fine_unary = self._plausible(prior_costs(fine, predicted, radii, weight), fine, predicted)
            refined = solve(potential, fine, cons, unary=fine_unary, **self._costs(fine), stick_cache=tables)
            if refined.energy <= fit.energy:
                fit = DPResult(refined.nodes, refined.energy, refined.stick_energy, fit.tables, fit.index)
        return fit, areas, cons

    def _guard(self, front: FrontEndResult, potential: np.ndarray, ycc: np.ndarray | None = None,
               predicted: np.ndarray | None = None, tables: dict | None = None) -> None:
        """This frame's leg-plausibility terms (TrackerParams.leg_plausibility; all None when off): the
        silhouette for the ankle-rise cost, the shanks' limb-width field, the shank-orientation cost; and
        the shanks' colour cost (appearance_cost; none until its models can tell the colours apart).
        tables: the frame's stick cache, which also keeps the limb-width field (the same for every
        hypothesis of the person's height: one field object, so their shanks share stick tables too)."""
        on = self.params.leg_plausibility
        self.silhouette = front.silhouette if on else None
        shanks = None
        if on:
            key = ("shank field", id(potential), id(front.distance), self.height)
            hit = None if tables is None else tables.get(key)
            if hit is not None and hit[0] is potential and hit[1] is front.distance:
                shanks = hit[2]
            else:
                shanks = shank_potentials(potential, front.distance, self.height)
                if tables is not None:
                    tables[key] = (potential, front.distance, shanks)  # holds both: the ids stay theirs
        if ycc is not None and predicted is not None:
            shanks = self.appearance.stick_potentials(potential, shanks, ycc, front.silhouette, predicted,
                                                      self.height)
        self.guard = {"stick_potentials": shanks,  # for dp.solve
                      "stick_costs": shank_orientation_costs(self.lengths) if on else None}

    def _costs(self, areas: list[SearchArea]) -> dict:
        """self.guard with the held sticks' length cost (length_cost.HELD_STICKS: all but the shanks) added
        to their stick costs: per px off the held length, length_cost × the mean potential of a barely
        confident fit (low_energy), so a stick's length changes only where the image fits it better than
        that (Gaussian field only: the squared one has no such scale). Not in the joint re-fit of the legs
        (_fit_legs): where both legs lie on one limb, a knee must be free to move along it, away from the
        other; held to its length it is pushed sideways instead, and the thighs never come close enough
        to be seen crossing."""
        per_px = self.params.length_cost * self.params.low_energy if self.params.field == "gaussian" else 0.0
        return {**self.guard, "stick_costs": with_length_costs(areas, self.lengths, per_px, HELD_STICKS,
                                                               self.guard["stick_costs"])}

    def _plausible(self, unary: list, areas: list[SearchArea], predicted: np.ndarray) -> list:
        """unary plus the cost of an ankle higher than walking lifts it (gait_plausibility), when on."""
        if self.silhouette is None:
            return unary
        return with_ankle_rise(unary, areas, self.silhouette, predicted, self.lengths, self.height)

    def _fit_legs(self, potential: np.ndarray, nodes: np.ndarray, predicted: np.ndarray,
                  cons: Constraints, tables: dict | None = None) -> np.ndarray:
        """Re-fit both legs jointly below the fitted hip, with a cost for the two knees sharing one spot.

        The tree DP lets both legs lie on the same valley at no cost, which is what they do when they
        cross; the exclusion term makes the two legs explain two things, and the priors decide which
        leg goes where. Exact: per-knee subtree tables from the DP, a min over knee pairs, and each chosen
        knee's best ankle from the same DP (dp.descendants: no second solve). Skipped
        when no pair of knees in reach is close enough for the exclusion to matter."""
        radii = self._radii()
        w = self.params.merge_fraction * self.height
        if np.linalg.norm(nodes[7] - nodes[8]) - radii[7] - radii[8] > 3 * w:
            return nodes
        areas = [SearchArea.around(p, 0, 1.0) for p in nodes]
        reach = np.minimum(radii, np.maximum(1.0, SEARCH_RADIUS * self.height))  # around a fit: not widened
        for k in LEG_NODES["a"] + LEG_NODES["b"]:
            areas[k] = SearchArea.around(nodes[k], int(np.ceil(reach[k])), 1.0)
        weight = self.params.prior_weight * float(self.lengths.mean())
        legs = [None] * 7 + prior_costs(areas[7:], predicted[7:], radii[7:], weight)  # fixed nodes: none
        unary = self._plausible(legs, areas, predicted)
        # only the legs below the fitted hip are searched (the rest is the fit, feasible and fixed)
        res = solve_subtrees(potential, areas, cons, 6, unary=unary, **self.guard, stick_cache=tables)
        if not np.isfinite(res.energy):
            return nodes
        trunk = figure.orientation(nodes[6] - nodes[1], self.d)
        cand, tab, keep = {}, {}, {}
        for s in "ab":
            knee = LEG_NODES[s][0]
            lo, hi = cons.angles[LEG_ANGLES[s][0]]
            pts = areas[knee].points()
            alpha = figure.wrap_deg(figure.orientation(pts - nodes[6], self.d) - trunk)
            table = np.where((alpha >= lo) & (alpha <= hi), res.tables[knee].ravel(), np.inf)
            keep[s] = np.flatnonzero(np.isfinite(table))  # the knees that can be chosen, in order
            cand[s], tab[s] = pts[keep[s]], table[keep[s]]
        if not (keep["a"].size and keep["b"].size):
            return nodes
        gx = cand["a"][:, 0, None] - cand["b"][None, :, 0]  # squared knee gaps as dx² + dy², no 3D array
        gy = cand["a"][:, 1, None] - cand["b"][None, :, 1]
        gap2 = gx * gx + gy * gy
        share = self.params.exclusion_weight * float(self.lengths[6]) * np.exp(-gap2 / (2 * w * w))
        total = tab["a"][:, None] + tab["b"][None, :] + share
        # over the feasible pairs only: the first minimum is the one over all pairs (the rest are inf)
        ia, ib = np.unravel_index(int(np.argmin(total)), total.shape)
        ia, ib = keep["a"][ia], keep["b"][ib]
        out = nodes.copy()
        out[7:] = descendants(res, areas, {7: int(ia), 8: int(ib)})[7:]  # each knee's best ankle
        return out

    def _recover_lost_leg(self, potential: np.ndarray, front: FrontEndResult,
                          nodes: np.ndarray) -> np.ndarray:
        """One leg lying off the silhouette while the other is fitted well (each leg's mean potential
        against low_energy), its knee or ankle on the other leg's limb: the prediction, not the silhouette,
        put it there, so it is searched again anywhere in reach of the hip, within anatomy alone
        (leg_separation.refit_lost_leg). Both legs fitted well but on one limb, while the silhouette
        shows a second (a leg whose thigh a hole cut followed the other): one is put on it
        (leg_separation.refit_shared_limb), labelled so each hip goes on as it moved before they met
        (leg_separation.hips_going_on). The frame's energy and status stay the main fit's."""
        if self.params.field != "gaussian":
            return nodes
        cons = self._constraints()
        outside = float(potential.max())
        poor = [leg_mean_on(potential, nodes, s, cons, outside) > self.params.low_energy for s in "ab"]
        if not any(poor):
            out = refit_shared_limb(potential, nodes, cons, front.distance, self.params.low_energy,
                                    self.height)
            return nodes if out is None else hips_going_on(out, self.thighs_apart, self.index - 1, self.d)
        if poor[0] == poor[1]:
            return nodes
        lost = "a" if poor[0] else "b"
        out = refit_lost_leg(potential, nodes, lost, cons, front.distance, self.params.low_energy,
                             self.height)
        return nodes if out is None else out

    def person_prior(self) -> PersonPrior | None:
        """Where this person should be in the next frame, for the front end to keep it by identity: the
        last figure moved on at its nodes' last velocities, each node within its search radius. None
        until two fits in a row give the velocities, and after a poor fit."""
        last = self.last
        if last is None or not self.started or not np.isfinite(last.nodes).all():
            return None
        before = self.before_last
        if before is None or not np.isfinite(before).all() or last.status != "ok":
            return None  # no velocity yet, or a poor fit: nothing is cut
        return PersonPrior(2 * last.nodes - before, PRIOR_RADII * self._radii(), self.height, self.d)

    def step(self, frame: np.ndarray, front: FrontEndResult | None = None,
             tables: dict | None = None) -> FrameResult:
        """Track one frame (front: its front end, if already computed). tables: a stick cache (dp.solve)
        for this frame's front end, shared by the trackers that fit it (two walking directions or leg
        labellings often search some sticks in the same places: the same tables, computed once)."""
        self.before_last = None if self.last is None else self.last.nodes
        result = self._track(frame, front, {} if tables is None else tables)
        self.event = None
        if np.isfinite(result.nodes).all():
            apart = abs(float(result.clinical[0] - result.clinical[2]))
            near, far = self.params.crossing_deg
            if not self.crossing and apart < near:
                self.crossing, self.event = True, "crossing"
            elif self.crossing and apart > far:
                self.crossing, self.event = False, "apart"
            if apart > far:
                self.thighs_apart = (*self.thighs_apart[-1:], (result.index, *result.clinical[[0, 2]]))
        return result

    def snapshot(self) -> FigureTracker:
        """A copy that tracks on independently of this one, as copy.deepcopy would, without copying
        what a step only ever replaces (results, fields, the front end): the predictor, whose arrays a
        step changes in place, the head tracker, whose template it replaces, and the colour models,
        which it updates, get their own."""
        other = copy.copy(self)
        other.predictor = self.predictor.copy()
        other.heads = list(self.heads)
        other.head = copy.copy(self.head)
        other.appearance = copy.deepcopy(self.appearance)  # its colour models learn in place
        return other

    def swapped_copy(self) -> FigureTracker:
        """This tracker with this frame's two fitted legs given to the other leg's history: the other
        answer to a crossing (the legs bounced off each other rather than passed)."""
        other = self.snapshot()
        if self._before_update is not None:
            predictor, learn, valid = self._before_update
            other.predictor = predictor.copy()
            other.predictor.update(learn[ANGLE_SWAP], valid[ANGLE_SWAP])
        if other.last is not None:
            other.last = copy.copy(other.last)  # swap_result_legs replaces its fields: this one's own
            swap_result_legs(other.last)
        return other

    def exchange_legs(self) -> None:
        """Call leg a b and b a from now on (the results already given out are the caller's to relabel):
        the predictor's states, the last figures."""
        self.predictor.permute(ANGLE_SWAP)
        self.thighs_apart = tuple((i, b, a) for i, a, b in self.thighs_apart)
        if self.before_last is not None:
            self.before_last = self.before_last[NODE_SWAP]
        if self._before_update is not None:
            predictor, learn, valid = self._before_update
            predictor = predictor.copy()  # (snapshots may share the tuple's)
            predictor.permute(ANGLE_SWAP)
            self._before_update = (predictor, learn[ANGLE_SWAP], valid[ANGLE_SWAP])

    def _track(self, frame: np.ndarray, front: FrontEndResult | None, tables: dict) -> FrameResult:
        """Track one frame (before the leg-identity check)."""
        index, self.index = self.index, self.index + 1
        time_s = index / self.fps
        front = self.front.process(frame, self.person_prior()) if front is None else front
        ext = extent(front.silhouette)
        if ext is not None and self.started and ext.height < self.params.min_height_fraction * self.height:
            ext = None
        if ext is None:
            if self.started:
                self._reset()
            self.last = nan_result(index, time_s, front, self.d)
            return self.last
        gray = front.gray if front.gray is not None else \
            as_gray(frame if front.aligned is None else front.aligned)  # camera shake undone
        ycc = front.ycc if self.params.appearance_cost else None  # (the front end's conversion)
        potential = front.field(self.params.field)
        predicted = alpha_hat = None
        head_score = float("nan")
        flags: dict[str, bool] = {}
        if not self.started:
            fit, areas = self._start(front, gray)
        else:
            if self._calibrate(ext.height):
                self.heads = []
                self.predictor.reset()  # its history is of the figure being replaced
                fit, areas = self._start(front, gray)
            else:
                predicted, alpha_hat, head_score = self._predict(gray)
                self._guard(front, potential, ycc, predicted, tables)
                fit, areas, cons = self._fit(potential, predicted, alpha_hat, tables)
                inside = None if np.isfinite(fit.energy) else np.clip(alpha_hat, *body.ANGLE_RANGES.T)
                if inside is not None and not np.array_equal(inside, alpha_hat):
                    # a prediction beyond anatomy (the LMS overshot) can leave no figure its areas allow:
                    # search around the nearest figure anatomy allows instead
                    alpha_hat = inside
                    predicted = figure.nodes_from_angles(predicted[0], alpha_hat, self.lengths, self.d)
                    self._guard(front, potential, ycc, predicted, tables)
                    fit, areas, cons = self._fit(potential, predicted, alpha_hat, tables)
        if not np.isfinite(fit.energy):
            result = nan_result(index, time_s, front, self.d, "low_confidence")
            result.predicted, result.alpha_predicted, result.areas = predicted, alpha_hat, areas
            self.started = self.started and predicted is not None
            self.last = result
            return result
        nodes = fit.nodes.copy()
        if predicted is not None:
            nodes = self._fit_legs(potential, nodes, predicted, cons, tables)
            nodes = self._recover_lost_leg(potential, front, nodes)
        alpha = figure.angles_from_nodes(nodes, self.d)
        learn = alpha.copy()
        flags.update(hidden_arms(nodes, front))
        flags["other_foreground"] = front.others is not None and bool(front.others.any())  # ignored blobs
        valid = np.ones(figure.N_STICKS, bool)
        for s, (j1, j2) in ARM_ANGLES.items():
            if flags[f"arm_{s}_hidden"]:
                valid[[j1, j2]] = False
        status = self._status(fit, head_score)
        if status == "ok" and predicted is not None:
            self._measure(potential, nodes)
        if status == "ok" and ycc is not None:  # colours learnt from sure fits only
            self.appearance.learn(ycc, nodes, self.height, self.d, front.silhouette, front.others)
        self._before_update = (self.predictor.copy(), learn, valid & (status == "ok"))
        self.predictor.update(learn, valid & (status == "ok"))
        self.heads = [*self.heads[-1:], nodes[0].copy()]  # the last two give the head's velocity
        if np.isfinite(head_score):
            self.head.refresh(gray, nodes[0], head_score)
        result = FrameResult(
            index, time_s, status, front, nodes, alpha, figure.clinical_angles(alpha), float(fit.energy),
            fit.stick_energy, self.d, predicted, alpha_hat, areas, fit.tables, head_score,
            self.lengths.copy(), flags,
        )
        if predicted is not None:
            result.radii = self._radii()
            result.prior_weight = self.params.prior_weight * float(self.lengths.mean())
        self.last = result
        return result


class Tracker:
    """Tracks one person through a sequence: finds the walking direction and keeps the legs apart.

    Where a single frame cannot decide, two FigureTrackers run side by side and the one whose figures
    cost less (energy plus prior, summed over the frames both fitted) is kept:
    * the walking direction: unless given (or set by an init figure), both directions are tracked
      over a first stretch (knees only bend one way, so the wrong one fits a stride worse): a second,
      the loser only half of one when the same direction has led over all its second half;
    * which leg is which: when the thighs have crossed, the tracker is taken back to the frame where
      they were closest and re-run from there with that frame's legs exchanged (they bounced instead
      of passing); both run a little longer and the labelling the next frames bear out is kept.
    Results are held while that is open, so `step` returns a list (possibly empty).
    """

    def __init__(self, background: np.ndarray, fps: float, params: TrackerParams = TrackerParams(),
                 init_nodes: np.ndarray | None = None, direction: int | None = None) -> None:
        self.params = params
        self.fps = float(fps)
        self.front = FrontEnd(background, params.front)
        dirs: tuple[int | None, ...] = (direction,) if direction is not None or init_nodes is not None \
            else (1, -1)
        self.hyps = [FigureTracker(background, fps, params, init_nodes, d) for d in dirs]
        self.held: list[list[FrameResult]] = [[] for _ in dirs]
        self.trial = max(1, round(params.direction_trial_s * self.fps)) if len(dirs) > 1 else None
        self.settled = max(2, round(params.direction_settled_s * self.fps))
        self.snaps: list[tuple] = []  # (tracker after the frame, frame, front end, thigh gap, result,
        # stick tables)
        self.settle = -1  # frames left before a labelling is decided (−1: none open)
        self.fork_from = 0  # index of the first frame the two labellings differ on
        self.recent: list[FrameResult] = []  # the last results of the tracked hypothesis, oldest first
        self.fork_before: list[FrameResult] = []  # the two results before a crossing fork's frame

    def step(self, frame: np.ndarray) -> list[FrameResult]:
        """Track one frame; returns the results that are final now."""
        front = self.front.process(frame, self._person_prior())
        tables: dict = {}  # the frame's stick tables, shared by the hypotheses (FigureTracker.step)
        for h, held in zip(self.hyps, self.held, strict=True):
            held.append(h.step(frame, front, tables))
        if len(self.hyps) == 1:
            keep = round(self.params.max_fork_s * self.fps) + 2  # a crossing's frames and two before
            self.recent = [*self.recent[-keep:], self.held[0][-1]]
        if self.trial is not None:
            return self._direction_trial()
        if len(self.hyps) == 2:
            self.settle -= 1
            return self._decide() if self.settle <= 0 else []
        return self._watch_crossing(frame, front, tables)

    def _person_prior(self) -> PersonPrior | list[PersonPrior] | None:
        """Where the person should be, for the front end to keep it by identity: the leading hypothesis's
        prediction; while the walking direction is on trial, every hypothesis's (the front end cuts only
        what none of them explains), until one direction is left: its figure is then the one sure
        figure the front end learns the legs' colours from."""
        if self.trial is None or len(self.hyps) == 1:
            return self.hyps[self._leader()].person_prior()
        priors = [h.person_prior() for h in self.hyps]
        return None if None in priors else priors

    def _direction_trial(self) -> list[FrameResult]:
        energies = np.array([[r.energy for r in held] for held in self.held], dtype=float)
        # a direction that stops fitting has lost: no endless trial
        fitted = np.isfinite(energies).sum(axis=1)
        moving = self._moving_direction()
        if moving is not None or self._settled(energies):  # the loser is no longer tracked; the trial
            # runs on with the one walking the way the person moves, else with the leader
            best = [h.d for h in self.hyps].index(moving) if moving is not None else self._leader()
            self.hyps, self.held = [self.hyps[best]], [self.held[best]]
        if np.isfinite(energies).all(axis=0).sum() < self.trial and (
                energies.shape[1] < self.trial or fitted.min() == fitted.max()):
            return []
        self.fork_from = 0
        self._steady_trial_labels()
        out = self._decide()
        self.trial = None
        return out

    def _moving_direction(self) -> int | None:
        """While both directions are on trial: the direction the person's head has travelled, once
        `settled` frames show it clearly (walking_direction), else None."""
        if len(self.hyps) != 2 or len(self.held[0]) < self.settled:
            return None
        heads = [np.stack([r.nodes[0] for r in held]) for held in self.held]
        i = int(np.argmax([np.isfinite(h).all(axis=1).sum() for h in heads]))  # the one that fitted most
        moving = direction_from_motion(heads[i], self.hyps[i].height)
        return moving if moving in [h.d for h in self.hyps] else None

    def _steady_trial_labels(self) -> None:
        """No crossing is forked during the direction trial: if the leader's legs moved on more steadily
        with its labels exchanged from some frame on (it took a crossing the wrong way), exchange them.
        The fits stay as they are; only which leg is called a changes, in its results and its state."""
        best = self._leader()
        held = self.held[best]
        j = exchange_frame(held)
        if j is None:
            return
        for r in held[j:]:
            swap_result_legs(r)  # the last one is the tracker's own `last`
        self.hyps[best].exchange_legs()

    def _settled(self, energies: np.ndarray) -> bool:
        """The direction is clear before the full trial: over at least `settled` frames both fitted, the
        same direction has had the lower summed cost on every frame of the second half of them (the
        first frames of a stride can favour either; a step later the wrong one has fitted a bent knee
        worse). The trial itself still lasts its full length (results held, no crossing forks), so the
        leader's results are those of the full trial; only the loser's frames are saved."""
        common = np.isfinite(energies).all(axis=0)
        n = int(common.sum())
        if n < self.settled or len(energies) != 2 or n != np.isfinite(energies).sum(axis=1).max():
            return False  # (one that missed frames the other fitted is decided by the full trial)
        lead = np.sign(np.cumsum(energies[0, common] - energies[1, common])[n // 2:])
        return bool(lead[0] != 0 and np.all(lead == lead[0]))

    def _watch_crossing(self, frame: np.ndarray, front: FrontEndResult, tables: dict) -> list[FrameResult]:
        """Hold results while the thighs cross, keeping a snapshot of the tracker after each frame (and
        the frame's stick tables, for a replay)."""
        h = self.hyps[0]
        result = self.held[0][-1]
        if h.crossing or h.event == "apart":
            apart = abs(float(result.clinical[0] - result.clinical[2]))
            self.snaps.append((h.snapshot(), frame, front, apart, result, tables))
            max_len = round(self.params.max_fork_s * self.fps)
            if h.event == "apart" or len(self.snaps) >= max_len:
                return self._fork()
            return []
        out, self.held[0] = self.held[0], []
        return out

    def _fork(self) -> list[FrameResult]:
        """Re-run from the closest frame of the crossing with its legs exchanged; release what precedes."""
        snaps, self.snaps = self.snaps, []
        held_ids = [id(r) for r in self.held[0]]
        snaps = [s for s in snaps if id(s[4]) in held_ids]
        if not snaps:
            out, self.held[0] = self.held[0], []
            return out
        m, gain = fork_frame([s[4] for s in snaps])
        other = snaps[m][0].swapped_copy()
        replayed = [other.step(s[1], s[2], s[5]) for s in snaps[m + 1:]]
        at = held_ids.index(id(snaps[m][4]))  # frame m's place among the held results
        out = self.held[0][:at]
        swapped_m = copy.copy(self.held[0][at])
        swap_result_legs(swapped_m)
        swapped_m.energy -= gain  # the same sticks, nearer to (or farther from) the prediction
        self.held = [self.held[0][at:], [swapped_m, *replayed]]
        self.hyps.append(other)
        before = [r for r in self.recent if r.index < swapped_m.index]
        self.fork_before = before[-2:] if len(before) >= 2 else []
        self.fork_from = 0
        self.settle = max(1, round(self.params.settle_s * self.fps))
        return out

    def _leader(self) -> int:
        """The hypothesis that fitted the most frames, then cost least over the frames all fitted."""
        if len(self.hyps) == 1:
            return 0
        e = np.array([[r.energy for r in held[self.fork_from:]] for held in self.held], dtype=float)
        common = np.isfinite(e).all(axis=0)
        fitted = np.isfinite(e).sum(axis=1)
        cost = e[:, common].sum(axis=1) if common.any() else np.zeros(len(e))
        if self.fork_before:  # a crossing: also how steadily each labelling's legs move on
            cost = cost + [continuity(self.fork_before + held[self.fork_from:]) for held in self.held]
        # Sums that agree within their stick tables' rounding (float32 products, stick_energy.pair_rtol;
        # energies ≥ 0, so it bounds the sums too) are a tie, e.g. a crossing's two labellings fitting
        # the same figure: the first (the labelling tracked so far) keeps the lead, as lexsort is stable.
        n = max(max(h._constraints().samples()) for h in self.hyps)
        cost = np.where(cost <= cost.min() + 2 * pair_rtol(n) * np.abs(cost).max(), cost.min(), cost)
        return int(np.lexsort((cost, -fitted))[0])

    def _decide(self) -> list[FrameResult]:
        """Keep the hypothesis that fitted the most frames, then the lowest summed cost over the frames
        both fitted (one that cannot fit the person, e.g. walking the wrong way, has lost)."""
        best = self._leader()
        out = self.held[best]
        self.hyps, self.held, self.snaps = [self.hyps[best]], [[]], []
        self.fork_before, self.recent = [], out[-2:]
        return out

    def finish(self) -> list[FrameResult]:
        """The results still held back, at the end of the input."""
        if len(self.hyps) > 1:
            return self._decide()
        out, self.held[0], self.snaps = self.held[0], [], []
        return out

    def run(self, frames: Iterable[np.ndarray]) -> Iterator[FrameResult]:
        """Track a sequence of frames, yielding every frame's final result in order."""
        for frame in frames:
            yield from self.step(frame)
        yield from self.finish()
