"""Two tracked legs on one limb while the silhouette shows a second one: one leg is re-fitted onto it
(leg_separation.refit_shared_limb) and the legs are labelled so each hip goes on as it moved before they
met (leg_separation.hips_going_on)."""

from __future__ import annotations

import numpy as np
import pytest
from test_lost_leg import setup

from tracker.leg_identity import NODE_SWAP
from tracker.leg_separation import hips_going_on, refit_shared_limb
from tracker.scene import SceneParams, render_scene
from tracker.tracking import TrackerParams

LOW_ENERGY = TrackerParams().low_energy


@pytest.fixture(scope="module")
def scene():
    return render_scene(SceneParams(n_frames=30))


def gap(scene) -> np.ndarray:
    return np.abs(scene.truth["hip_flex_a"] - scene.truth["hip_flex_b"])


@pytest.mark.parametrize("onto", ["a", "b"])
def test_legs_on_one_limb_get_one_each(scene, onto):
    """Legs wide apart, both fitted on one of them (either): one leg is put back on the other limb."""
    i = int(np.argmax(gap(scene)))
    front, true, cons, _ = setup(scene, i)
    shared = np.round(true)
    if onto == "a":
        shared[[8, 10]] = shared[[7, 9]] + [1.0, 0.0]
    else:
        shared[[7, 9]] = shared[[8, 10]] + [1.0, 0.0]
    out = refit_shared_limb(front.potential, shared, cons, front.distance, LOW_ENERGY, scene.params.body_px)
    assert out is not None
    same = np.linalg.norm(out[7:] - true[7:], axis=1)
    other = np.linalg.norm(out[NODE_SWAP][7:] - true[7:], axis=1)
    assert min(same.max(), other.max()) <= 0.03 * scene.params.body_px
    assert np.array_equal(out[:7], shared[:7])  # the rest of the figure is held


def test_legs_apart_or_really_overlapping_are_left_alone(scene):
    """The true figure (one leg per limb) does not share a limb; where the true legs overlap, both on
    one limb, no second limb shows."""
    i = int(np.argmax(gap(scene)))
    front, true, cons, _ = setup(scene, i)
    assert refit_shared_limb(front.potential, np.round(true), cons, front.distance, LOW_ENERGY,
                             scene.params.body_px) is None
    j = int(np.argmin(gap(scene)))
    front, true, cons, _ = setup(scene, j)
    shared = np.round(true)
    shared[[8, 10]] = shared[[7, 9]]
    assert refit_shared_limb(front.potential, shared, cons, front.distance, LOW_ENERGY,
                             scene.params.body_px) is None


def test_the_hips_go_on_as_they_moved(scene):
    """The truth some frames after two frames with the thighs apart, labelled either way: the labelling
    whose hip angles carry on the two frames' rates is the truth's, before and after the crossing (legs
    pass), wherever the thighs are apart enough to show two limbs (not crossing)."""
    hip_a, hip_b = scene.truth["hip_flex_a"], scene.truth["hip_flex_b"]
    near, far = TrackerParams().crossing_deg
    checked = 0
    for i in range(1, 25):
        if gap(scene)[i - 1] > far and gap(scene)[i] > far and gap(scene)[i + 1] <= far:  # they start to meet
            apart = ((i - 1, hip_a[i - 1], hip_b[i - 1]), (i, hip_a[i], hip_b[i]))
            for k in range(i + 1, min(i + 10, 30)):
                if gap(scene)[k] < near:
                    continue
                true = scene.nodes[k]
                assert np.array_equal(hips_going_on(true, apart, k, 1), true)
                assert np.array_equal(hips_going_on(true[NODE_SWAP], apart, k, 1), true)
                checked += 1
    assert checked >= 6
    assert np.array_equal(hips_going_on(scene.nodes[5][NODE_SWAP], (), 5, 1), scene.nodes[5][NODE_SWAP])
