"""The front end on rendered scenes with exact masks: silhouettes, skeletons, fields."""

from __future__ import annotations

import numpy as np
import pytest

from tracker import evaluation
from tracker.camera_shake import frame_shift
from tracker.frontend import FrontEnd, FrontEndParams
from tracker.potential import potential_gaussian, potential_squared, sigma_field
from tracker.scene import SceneParams, all_nuisances, render_scene
from tracker.silhouette import SilhouetteParams, as_gray, segment_all
from tracker.skeleton import quasi_euclidean_distance, skeleton


def mean_iou(scene, params=FrontEndParams()) -> float:
    front = FrontEnd(scene.background, params)
    ious = []
    for frame, mask in zip(scene.frames, scene.masks, strict=True):
        sil = front.process(frame).silhouette
        ious.append((sil & mask).sum() / (sil | mask).sum())
    return float(np.mean(ious))


@pytest.mark.parametrize("colour", [True, False])
def test_silhouette_iou_clean(colour):
    scene = render_scene(SceneParams(n_frames=30, colour=colour, seed=3))
    assert mean_iou(scene) >= 0.95


@pytest.mark.parametrize("mode", ["treadmill", "overground"])
def test_silhouette_iou_all_nuisances(mode):
    scene = render_scene(all_nuisances(SceneParams(n_frames=30, mode=mode, seed=4)))
    assert mean_iou(scene) >= 0.85


def test_shadow_and_gain_handling_matter():
    """Without gain compensation and shadow removal the nuisance scenes really are worse."""
    scene = render_scene(all_nuisances(SceneParams(n_frames=20, seed=5)))
    naive = FrontEndParams(SilhouetteParams(gain=False, shadows=False))
    assert mean_iou(scene) > mean_iou(scene, naive) + 0.02


def test_empty_frame_is_no_person():
    scene = render_scene(SceneParams(n_frames=2))
    both = FrontEndParams(fields=("gaussian", "squared"))
    result = FrontEnd(scene.background, both).process(scene.background)
    assert not result.has_person and not result.skeleton.any()
    assert np.all(result.potential == 1.0)
    assert np.all(result.potential_squared > 0)


def test_potential_valleys_follow_the_body():
    """Eq. 3.4 is low on the true sticks and ~1 far from the body."""
    scene = render_scene(SceneParams(n_frames=10, seed=1))
    result = FrontEnd(scene.background).process(scene.frames[5])
    nodes = scene.nodes[5]
    on_trunk = np.linspace(nodes[1], nodes[6], 20)
    values = result.potential[np.round(on_trunk[:, 1]).astype(int), np.round(on_trunk[:, 0]).astype(int)]
    assert values.mean() < 0.2
    assert result.potential[:10, :10].min() == 1.0


def skeleton_on_sticks(params) -> float:
    """Mean share, over frames whose legs do not overlap, of skeleton points within 2 px of a true stick
    (feet and hands left out: evaluation.skeleton_on_sticks)."""
    scene = render_scene(params)
    front = FrontEnd(scene.background)
    skeletons = {i: front.process(f).skeleton for i, f in enumerate(scene.frames)}
    shares = evaluation.skeleton_on_sticks(scene, skeletons)
    assert len(shares) >= 5
    return float(np.mean(list(shares.values())))


@pytest.mark.parametrize("colour", [True, False])
def test_skeleton_lies_on_the_true_sticks(colour):
    assert skeleton_on_sticks(SceneParams(n_frames=40, colour=colour, seed=2)) >= 0.9


@pytest.mark.parametrize("colour", [True, False])
def test_front_end_equals_its_stages_bit_for_bit(colour):
    """FrontEnd shares work between its stages (one colour conversion, the first frame's own silhouette,
    the background's half resolution); every product equals the stages run one by one from scratch."""
    scene = render_scene(all_nuisances(SceneParams(n_frames=6, colour=colour, seed=7)))
    bg = scene.background
    params = FrontEndParams(fields=("gaussian", "squared"))
    front = FrontEnd(bg, params)
    previous = None
    for frame in scene.frames:
        got = front.process(frame)
        person = previous if previous is not None else segment_all(frame, bg)[1].astype(np.uint8)
        assert np.array_equal(got.shift, frame_shift(as_gray(frame), as_gray(bg).astype(np.float32), person))
        assert got.aligned is None  # the scenes do not shake
        diff, sil, t, others = segment_all(frame, bg, previous=previous)
        dist = quasi_euclidean_distance(sil)
        sk = skeleton(dist)
        sigma = sigma_field(sk, dist)
        want = dict(difference=diff, silhouette=sil, others=others, distance=dist, skeleton=sk, sigma=sigma,
                    potential=potential_gaussian(sk, sigma), potential_squared=potential_squared(sk))
        assert got.threshold == t
        for name, value in want.items():
            assert np.array_equal(getattr(got, name), value), name
        previous = sil.astype(np.uint8) if sil.any() else None
