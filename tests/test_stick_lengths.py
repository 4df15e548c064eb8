"""Held stick lengths: with the length cost on (TrackerParams.length_cost, off by default) the fitted
sticks keep the person's lengths, so the hip is not drawn down to the skeleton's fork at the crotch
(rendered clean scene, exact truth); and the cost is what it says."""

from __future__ import annotations

import numpy as np
import pytest

from tracker import figure
from tracker.dp import SearchArea
from tracker.evaluation import evaluate, track_scene
from tracker.length_cost import length_cost_table, with_length_costs
from tracker.scene import LENGTHS, SceneParams, render_scene
from tracker.tracking import TrackerParams

HELD = TrackerParams(length_cost=1.0)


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


def test_clean_targets_are_met_with_the_length_cost():
    """Issue #3's clean target with the cost on: every hip and knee flexion MAE ≤ 4° and no swap over the
    default 60-frame scene (3.2 / 3.7 / 3.1 / 3.6°; without it knee b is at 4.03°)."""
    scene = render_scene(SceneParams(n_frames=60))
    acc = evaluate(track_scene(scene, HELD), scene)
    assert acc.tracked == acc.frames == 60 and acc.swaps == 0
    assert max(acc.mae.values()) <= 4.0, acc.mae
