"""Each leg on a limb of its own: the automatic start, and legs that came to share one limb."""

from __future__ import annotations

import numpy as np
import pytest

from tracker import body
from tracker.dp import Constraints, SearchArea, solve
from tracker.frontend import FrontEnd
from tracker.leg_identity import NODE_SWAP
from tracker.leg_separation import second_limb, share_one_limb
from tracker.scene import SceneParams, render_scene
from tracker.start import fit_start, union_area
from tracker.tracking import TrackerParams

LOW_ENERGY = TrackerParams().low_energy


def first_frame(**kw):
    scene = render_scene(SceneParams(n_frames=1, **kw))
    return scene, FrontEnd(scene.background).process(scene.frames[0])


def leg_errors(nodes: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Knee and ankle errors (px) under the leg labelling that fits best (a start cannot know it)."""
    same = np.linalg.norm(nodes[7:] - truth[7:], axis=1)
    other = np.linalg.norm(nodes[NODE_SWAP][7:] - truth[7:], axis=1)
    return same if same.sum() <= other.sum() else other


@pytest.mark.parametrize("nuisance, phase", [("jpeg", 0.0), ("holes", 0.0), ("jpeg", 0.1), ("holes", 0.1)])
def test_both_legs_get_a_limb_when_one_shows_poorly(nuisance, phase):
    """Leading shoe lost against the dark ground (JPEG) or a camouflage patch on a thigh: without the
    check the start puts both legs on the other limb (an ankle ~50 px off); with it, one leg is re-fitted
    onto the limb the other leaves unexplained."""
    scene, front = first_frame(start_phase=phase, **{nuisance: True})
    h = scene.params.body_px
    alone, _, _ = fit_start(front.potential, front.silhouette, front.distance, 1)
    fit, _, _ = fit_start(front.potential, front.silhouette, front.distance, 1, low_energy=LOW_ENERGY)
    assert leg_errors(alone.nodes, scene.nodes[0]).max() > 0.2 * h  # the failure this guards against
    assert leg_errors(fit.nodes, scene.nodes[0]).max() <= 0.1 * h
    assert fit.nodes[7, 0] > fit.nodes[8, 0]  # leg a is the leading one (walking to +x)


@pytest.mark.parametrize("phase", [0.0, 0.5])
def test_a_start_with_two_legs_apart_is_kept(phase):
    """Where the tree DP already has one leg on each limb, the start is left as it is."""
    _, front = first_frame(start_phase=phase)
    alone, _, _ = fit_start(front.potential, front.silhouette, front.distance, 1)
    fit, _, _ = fit_start(front.potential, front.silhouette, front.distance, 1, low_energy=LOW_ENERGY)
    assert np.array_equal(fit.nodes, alone.nodes)


def test_legs_on_one_limb_are_found_and_moved_apart():
    """A figure with both legs on the trailing limb (leg a copied onto leg b) shares one limb; the
    re-fit puts a leg back on the leading limb. The start's own figure, one leg per limb, does not."""
    scene, front = first_frame()
    h = scene.params.body_px
    fit, height, areas = fit_start(front.potential, front.silhouette, front.distance, 1,
                                   low_energy=LOW_ENERGY)
    lengths = body.stick_lengths_for_height(height)
    cons = Constraints(np.stack([lengths * 0.75, lengths * 1.25], axis=1), body.ANGLE_RANGES, 1, 1.5,
                       nominal=lengths)
    assert leg_errors(fit.nodes, scene.nodes[0]).max() <= 0.1 * h
    assert not share_one_limb(front.potential, fit.nodes, cons, front.distance, LOW_ENERGY)
    collapsed = fit.nodes.copy()
    collapsed[[7, 9]] = fit.nodes[[8, 10]] + np.array([1.0, 0.0])
    assert share_one_limb(front.potential, collapsed, cons, front.distance, LOW_ENERGY)
    one = solve(front.potential, [SearchArea.around(p, 0, 1.0) for p in collapsed], cons)
    step = int(max(1.0, round(0.025 * height)))
    res = second_limb(front.potential, one, union_area(areas[7], areas[8]), areas[9], cons, front.distance,
                      LOW_ENERGY, step)
    assert res is not None
    assert leg_errors(res.nodes, scene.nodes[0]).max() <= 0.1 * h
