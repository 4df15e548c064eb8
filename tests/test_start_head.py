"""The start's head: its centre a radius below the top of the silhouette, also where the head is eroded
(a face before a background of its colour) and the top of the trunk is wider than what is left of it."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tracker import body
from tracker.frontend import FrontEnd
from tracker.scene import SceneParams, all_nuisances, render_scene
from tracker.skeleton import quasi_euclidean_distance
from tracker.start import extent, head_estimate


def head_on_trunk(shave: int) -> tuple[np.ndarray, np.ndarray, float]:
    """A silhouette of a head disc (radius 0.065 H) on a trunk twice as wide, the trunk's top level with
    the head's chin, and the head's top and front shaved by `shave` px: (silhouette, true centre, H)."""
    h = 150.0
    r = body.HEAD_RADIUS * h
    sil = np.zeros((240, 160), np.uint8)
    centre = np.array([80.0, 40.0])
    cv2.circle(sil, (80, 40), int(round(r)), 1, -1)
    sil[:int(centre[1] - r) + shave] = 0  # the top of the head lost …
    sil[:, int(centre[0] + r) - shave:] = 0  # … and its front
    chin = int(round(centre[1] + r))
    sil[chin - 2:int(40 - r + h), 80 - int(2 * r):80 + int(2 * r)] = 1  # shoulders, trunk and legs
    return sil.astype(bool), centre, h


@pytest.mark.parametrize("shave", [0, 2])
def test_the_head_centre_is_a_radius_below_the_top(shave):
    sil, centre, h = head_on_trunk(shave)
    ext = extent(sil)
    est = head_estimate(sil, quasi_euclidean_distance(sil), ext, float(ext.height))
    assert np.abs(est - centre).max() <= max(2, shave)  # not on the trunk's top, ~2 r lower


def test_eroded_heads_of_rendered_scenes_are_found():
    """The first frame of every seed's all-nuisance scene (the old rule, the farthest point from the
    contour in a band 2.2 r deep, put three of ten heads on the top of the trunk, 13 px low)."""
    errors = []
    for seed in range(10):
        scene = render_scene(all_nuisances(SceneParams(n_frames=1, seed=seed)))
        front = FrontEnd(scene.background).process(scene.frames[0])
        ext = extent(front.silhouette)
        est = head_estimate(front.silhouette, front.distance, ext, float(ext.height))
        errors.append(np.linalg.norm(est - scene.nodes[0][0]))
    assert max(errors) <= 0.04 * SceneParams().body_px, np.round(errors, 1)
