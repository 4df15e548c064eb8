"""Held stick lengths: with the length cost on (TrackerParams.length_cost, off by default) the fitted
sticks keep the person's lengths, so the hip is not drawn down to the skeleton's fork at the crotch
(rendered clean scene, exact truth); and the cost is what it says. Measured on the person
(TrackerParams.person_lengths, off by default: tracker/person_lengths.py) the held lengths are the true
sticks, also of a person not built to Winter's proportions."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tracker import figure
from tracker import scene as scene_module
from tracker.dp import SearchArea
from tracker.evaluation import evaluate, track_scene
from tracker.length_cost import length_cost_table, with_length_costs
from tracker.person_lengths import measured_lengths
from tracker.scene import LENGTHS, SceneParams, all_nuisances, render_scene
from tracker.tracking import TrackerParams

# With the default predictor (none, the last figure), under which the figures below were measured. (With
# the paper's adaptive one, since the shanks are left free of the cost, the clean row's knee a is 4.16°.)
HELD = TrackerParams(length_cost=1.0)
MEASURED = TrackerParams(length_cost=1.0, person_lengths=True)
# A person built otherwise than Winter's average (about the dog-walker's build: short shanks, long trunk)
OTHER_BUILD = {"shank": 0.8, "trunk": 1.15, "thigh": 1.1}
CALIBRATED = 34  # frames: the first second (30 at 30 fps) is measured, its end sets the held lengths


def true_sticks(scene) -> np.ndarray:
    """(10,) the scene's stick lengths (constant over the clip)."""
    return np.median(figure.stick_lengths(scene.nodes), axis=0)


@pytest.fixture
def other_build(monkeypatch):
    """A scene of a person with OTHER_BUILD's segment proportions (scene.SEG patched for its rendering)."""
    for name, f in OTHER_BUILD.items():
        monkeypatch.setitem(scene_module.SEG, name, scene_module.SEG[name] * f)
    return render_scene(SceneParams(n_frames=CALIBRATED))


def ok_frames(results) -> list[int]:
    return [i for i, r in enumerate(results) if r.status == "ok"]


@pytest.fixture(scope="module")
def clean():
    scene = render_scene(SceneParams(n_frames=30))
    results = track_scene(scene, HELD)
    ok = ok_frames(results)
    return scene, results, np.stack([results[i].nodes for i in ok]), scene.nodes[ok]


def test_length_cost_table_is_the_length_deviation():
    a, b = SearchArea.around((10, 20), 2, 2.0), SearchArea.around((14, 50), 3, 1.0)
    brute = [[0.3 * abs(float(np.hypot(*(q - p))) - 29.0) for q in b.points()] for p in a.points()]
    np.testing.assert_allclose(length_cost_table(a, b, 29.0, 0.3), brute, rtol=1e-12, atol=1e-12)


def test_length_costs_add_to_the_given_stick_costs():
    areas = [SearchArea.around((3.0 * i, 5.0 * i), 1, 1.0) for i in range(figure.N_NODES)]
    held = np.full(figure.N_STICKS, 5.0)
    theta = np.ones((9, 9))
    costs = with_length_costs(areas, held, 0.5, (7, 8), {7: lambda th: 2 * th})
    assert set(costs) == {7, 8}
    np.testing.assert_allclose(costs[7](theta), length_cost_table(areas[6], areas[7], 5.0, 0.5) + 2.0)
    np.testing.assert_allclose(costs[8](theta), length_cost_table(areas[6], areas[8], 5.0, 0.5))
    assert with_length_costs(areas, held, 0.0, (7, 8)) is None


def test_calibrated_lengths_are_the_true_sticks(clean):
    """The held lengths (Winter's fractions × the tallest silhouette of the first second) are the scene's
    sticks within 2 %: the calibration is not what made the fitted legs short."""
    scene, results, _, _ = clean
    np.testing.assert_allclose(results[-1].lengths, LENGTHS * scene.params.body_px, rtol=0.02)


def test_measured_lengths_are_the_true_sticks():
    """Measured on the first second's fits, the held trunk and thighs are the scene's within 2 %, its
    shanks within 8 % (the fits' ankles sit ~2 px above the joint, where the shank's skeleton meets the
    foot's: 6.6 % short), the rest Winter's fractions × the tallest silhouette within 2 %."""
    scene = render_scene(SceneParams(n_frames=CALIBRATED))
    held, true = track_scene(scene, MEASURED)[-1].lengths, LENGTHS * scene.params.body_px
    np.testing.assert_allclose(held[:8], true[:8], rtol=0.02)
    np.testing.assert_allclose(held[8:], true[8:], rtol=0.08)


def test_measured_lengths_of_exact_figures_are_exact():
    """Given the true figures, the measurement returns the true shanks (from the bent-knee frames) and
    the true trunk + thigh sum, split at Winter's ratio; a hip slid down the trunk (what the skeleton's
    fork does to the fit) changes neither."""
    scene = render_scene(SceneParams(n_frames=30))
    h, true = scene.params.body_px, true_sticks(scene)
    held = measured_lengths(scene.nodes, h, scene.params.direction)
    np.testing.assert_allclose(held, true, rtol=1e-6)
    slid = scene.nodes.copy()
    down = slid[:, 6] - slid[:, 1]
    slid[:, 6] += 0.05 * down  # 5 % of the trunk: trunk 5 % long, thighs ~6 % short
    ratio = np.median(figure.stick_lengths(slid) / figure.stick_lengths(scene.nodes), axis=0)
    assert ratio[5] > 1.04 and ratio[6] < 0.95, ratio
    np.testing.assert_allclose(measured_lengths(slid, h, 1)[5:8], true[5:8], rtol=0.005)


def test_a_neck_base_slid_along_the_trunk_changes_no_measured_length():
    """The neck base lies on the straight line of neck and trunk, where the skeleton cannot place it: slid
    down 10 % of the trunk (neck ~25 % long, trunk 10 % short), the measured lengths are still the true
    ones, measured from the matched head (summed from the neck base, the trunk + thigh came out 5 %
    short)."""
    scene = render_scene(SceneParams(n_frames=30))
    h, true = scene.params.body_px, true_sticks(scene)
    slid = scene.nodes.copy()
    slid[:, 1] += 0.1 * (slid[:, 6] - slid[:, 1])
    ratio = np.median(figure.stick_lengths(slid) / figure.stick_lengths(scene.nodes), axis=0)
    assert ratio[0] > 1.2 and ratio[5] < 0.91, ratio
    np.testing.assert_allclose(measured_lengths(slid, h, scene.params.direction), true, rtol=0.005)


@pytest.mark.parametrize("seed, nuisances", [(3, "all"), (7, "illumination")])
def test_the_measured_lengths_keep_the_legs_apart_where_they_cross(seed, nuisances):
    """Two rendered rows whose legs swapped for the rest of the run at the second crossing under the cost
    and measured lengths (16 of 60 frames each): the chain measured from the neck base came out 3–6 %
    long, the shanks 7–9 % short and held, and the swing leg's knee slid down its shank, off the thigh.
    Measured from the head, with the shanks free of the cost, no frame is swapped and the nuisance target
    (hip and knee MAE ≤ 6°) is met."""
    base = SceneParams(n_frames=60, seed=seed)
    params = all_nuisances(base) if nuisances == "all" else dataclasses.replace(base, **{nuisances: True})
    scene = render_scene(params)
    acc = evaluate(track_scene(scene, MEASURED), scene)
    assert acc.swaps == 0 and max(acc.mae.values()) <= 6.0, (acc.swaps, acc.mae)


def test_lengths_follow_a_person_of_other_proportions(other_build):
    """A person with 20 % shorter shanks and a 15 % longer trunk than Winter's: the measured shanks are
    the true ones within 3 % and the trunk + thigh sum within 6 %, where Winter's fractions of the height
    are 28 % and 9 % off."""
    scene = other_build
    true = true_sticks(scene)
    chain = [5, 6]

    def off(lengths: np.ndarray) -> tuple[float, float]:
        return (float(abs(lengths[8:].mean() / true[8:].mean() - 1)),
                float(abs(lengths[chain].sum() / true[chain].sum() - 1)))

    measured = off(track_scene(scene, MEASURED)[-1].lengths)
    winter = off(track_scene(scene, HELD)[-1].lengths)
    assert measured[0] <= 0.03 and measured[1] <= 0.06, (measured, winter)
    assert winter[0] > 0.25 and winter[1] > 0.08, winter


def test_fitted_trunk_and_thighs_keep_the_true_lengths(clean):
    """Median fitted trunk length within 2 % of the truth and the thighs' (both legs pooled: no labelling
    needed) within 3 %. With the ±10 % tolerance alone the fit slid the hip down to the skeleton's fork:
    trunk 3 % long, thighs 7 % short on this scene. (The near shank stays ~6 % short either way.)"""
    _, _, fit, true = clean
    ratio = figure.stick_lengths(fit) / figure.stick_lengths(true)
    trunk, thighs = float(np.median(ratio[:, 5])), float(np.median(ratio[:, 6:8]))
    assert abs(trunk - 1) <= 0.02 and abs(thighs - 1) <= 0.03, (trunk, thighs)


def test_hip_is_not_drawn_to_the_skeleton_fork(clean):
    """The skeleton of trunk and thighs forks at the crotch, ~0.07 body heights below the hip joint; the
    fitted hip's median vertical error stays within 1.25 px (2.1 px low with the tolerance alone)."""
    _, _, fit, true = clean
    dy = float(np.median(fit[:, 6, 1] - true[:, 6, 1]))
    assert abs(dy) <= 1.25, dy


def test_without_the_length_cost_the_hip_slides_down(clean):
    """The same scene tracked with length_cost=0 (the tolerance alone) has its hip lower and its thighs
    shorter than with it: the cost is what keeps them there."""
    scene, _, fit, true = clean
    results = track_scene(scene, TrackerParams(length_cost=0.0))
    ok = ok_frames(results)
    loose, loose_true = np.stack([results[i].nodes for i in ok]), scene.nodes[ok]

    def hip_and_thighs(nodes: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
        thighs = figure.stick_lengths(nodes)[:, 6:8] / figure.stick_lengths(truth)[:, 6:8]
        return float(np.median(nodes[:, 6, 1] - truth[:, 6, 1])), float(np.median(thighs))

    (hip, thigh), (hip0, thigh0) = hip_and_thighs(fit, true), hip_and_thighs(loose, loose_true)
    assert hip0 > hip + 0.75 and thigh0 < thigh - 0.03, (hip, thigh, hip0, thigh0)


@pytest.mark.parametrize("params", [HELD, MEASURED], ids=["winter", "measured"])
def test_clean_targets_are_met_with_the_length_cost(params):
    """Issue #3's clean target with the cost on, at Winter's or the measured lengths: every hip and knee
    flexion MAE ≤ 4° and no swap over the default 60-frame scene (3.5 / 3.9 / 3.3 / 3.5°, measured
    3.8 / 3.9 / 3.2 / 3.4°; without the cost knee a is at 4.19°)."""
    scene = render_scene(SceneParams(n_frames=60))
    acc = evaluate(track_scene(scene, params), scene)
    assert acc.tracked == acc.frames == 60 and acc.swaps == 0
    assert max(acc.mae.values()) <= 4.0, acc.mae
