"""A tracked leg lying off the silhouette is searched again where the silhouette shows a limb the other
leg does not explain (leg_separation.refit_lost_leg, tracking.FigureTracker._recover_lost_leg)."""

from __future__ import annotations

import numpy as np
import pytest

from tracker import body, figure
from tracker.dp import Constraints
from tracker.evaluation import evaluate, track_scene
from tracker.frontend import FrontEnd
from tracker.leg_separation import leg_mean_on, refit_lost_leg
from tracker.scene import SceneParams, all_nuisances, render_scene
from tracker.tracking import TrackerParams

LOW_ENERGY = TrackerParams().low_energy


@pytest.fixture(scope="module")
def scene():
    return render_scene(SceneParams(n_frames=30))


def frame_with(scene, widest: bool) -> int:
    """The frame whose thighs are farthest apart (or closest)."""
    gap = np.abs(scene.truth["hip_flex_a"] - scene.truth["hip_flex_b"])
    return int(np.argmax(gap) if widest else np.argmin(gap))


def setup(scene, i: int):
    front = FrontEnd(scene.background).process(scene.frames[i])
    true = scene.nodes[i]
    lengths = figure.stick_lengths(true)
    cons = Constraints(np.stack([lengths * 0.9, lengths * 1.1], axis=1), body.ANGLE_RANGES, 1, 1.5,
                       nominal=lengths)
    lost = np.round(true)  # leg b on leg a's thigh, its shank across to the midpoint between the feet
    lost[8] = lost[7]
    lost[10] = np.round((true[9] + true[10]) / 2)
    return front, true, cons, lost


def test_a_leg_on_the_other_thigh_is_put_back_on_its_limb(scene):
    i = frame_with(scene, widest=True)
    front, true, cons, lost = setup(scene, i)
    outside = float(front.potential.max())
    assert leg_mean_on(front.potential, lost, "b", cons, outside) > LOW_ENERGY  # it lies off the silhouette
    assert leg_mean_on(front.potential, lost, "a", cons, outside) <= LOW_ENERGY
    out = refit_lost_leg(front.potential, lost, "b", cons, front.distance, LOW_ENERGY, scene.params.body_px)
    assert out is not None
    assert np.linalg.norm(out[[8, 10]] - true[[8, 10]], axis=1).max() <= 0.03 * scene.params.body_px
    assert np.array_equal(out[:8], lost[:8]) and np.array_equal(out[9], lost[9])  # the rest is held


def test_a_shank_folded_onto_the_other_foot_is_put_back_on_its_limb(scene):
    """Leg a's knee on its own thigh, its shank folded back across the gap onto leg b's foot (a knee
    predicted still bending while it straightens): its ankle lies on the other leg's limb, and the leg
    is re-fitted onto its own."""
    i = frame_with(scene, widest=True)
    front, true, cons, _ = setup(scene, i)
    folded = np.round(true)
    folded[9] = folded[10]
    outside = float(front.potential.max())
    assert leg_mean_on(front.potential, folded, "a", cons, outside) > LOW_ENERGY
    out = refit_lost_leg(front.potential, folded, "a", cons, front.distance, LOW_ENERGY, scene.params.body_px)
    assert out is not None
    assert np.linalg.norm(out[[7, 9]] - true[[7, 9]], axis=1).max() <= 0.03 * scene.params.body_px
    assert np.array_equal(np.delete(out, [7, 9], axis=0), np.delete(folded, [7, 9], axis=0))


def test_no_second_limb_no_refit(scene):
    """Where the legs overlap, the held leg explains the only limb: nothing confident is left for the
    lost one, and it is left where it is."""
    i = frame_with(scene, widest=False)
    front, true, cons, lost = setup(scene, i)
    lost[10] = np.round(true[10] + np.array([0.3, -0.05]) * scene.params.body_px)  # off, ahead of the shins
    lost[8] = np.round((true[6] + lost[10]) / 2)
    out = refit_lost_leg(front.potential, lost, "b", cons, front.distance, LOW_ENERGY, scene.params.body_px)
    assert out is None


def test_the_treadmill_scene_with_all_nuisances_keeps_its_legs():
    """Seed 0, all nuisances: the LMS led leg b onto leg a's thigh at frame 29 and its shank folded
    across the gap for ten frames (hip b 10°, knee b 15° MAE, 13 swaps); with the lost leg searched
    again, the nuisance target holds (every MAE ≤ 6°, no swaps)."""
    scene = render_scene(all_nuisances(SceneParams(n_frames=60)))
    acc = evaluate(track_scene(scene), scene)
    assert acc.tracked == acc.frames and acc.swaps == 0
    assert max(acc.mae.values()) <= 6.0, acc.mae
