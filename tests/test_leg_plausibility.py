"""Legs kept to walking (TrackerParams.leg_plausibility): the DP's per-stick orientation cost against
brute force, the cost terms' zero ranges, and a rendered walker with a dog-like blob at his feet."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
from test_dp import nominal_brute_force

from tracker import body
from tracker.dp import Constraints, SearchArea, solve
from tracker.evaluation import evaluate, track_scene
from tracker.figure import N_NODES, PARENT, stick_lengths
from tracker.gait_plausibility import SHANK_RANGE, ankle_rise_costs, ground_row, shank_orientation_costs
from tracker.limb_support import LIMB_HALF_WIDTH, shank_field
from tracker.scene import SceneParams, render_scene
from tracker.stick_energy import pair_energy_table
from tracker.tracking import TrackerParams

FREE = np.tile([-180.0, 180.0], (N_NODES - 1, 1))


def small_problem(seed: int):
    """A random smooth field, single points for the upper body and 3×3 areas at the knees and ankles
    around a random figure (9^4 combinations)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:64, 0:48].astype(float)
    field = 0.5 + 0.01 * (yy - xx)
    for _ in range(6):
        cy, cx, s = rng.uniform(0, 64), rng.uniform(0, 48), rng.uniform(4, 10)
        field -= 0.3 * np.exp(-((yy - cy) ** 2 + (xx - cx) ** 2) / (2 * s * s))
    field = (field - field.min() + 0.05).astype(np.float32)
    nodes = np.array([[24, 6], [24, 13], [20, 22], [28, 22], [18, 30], [30, 30], [24, 32], [20, 44],
                      [28, 44], [16, 56], [26, 57]], float) + rng.integers(-2, 3, (N_NODES, 2))
    return field, [SearchArea.around(n, int(k >= 7), 1.0) for k, n in enumerate(nodes)], nodes


@pytest.mark.parametrize("seed", [1, 2])
def test_stick_costs_equal_brute_force(seed):
    """A cost of each shank's orientation added per stick: the DP's optimum is brute force's."""
    field, areas, nodes = small_problem(seed)
    lengths = stick_lengths(nodes)
    cons = Constraints(np.stack([lengths * 0.7, lengths * 1.4], 1), FREE, 1, 1.0, nominal=lengths)

    def tilt(theta):  # a preference for shanks leaning 20° forward: changes the answer here
        return 0.05 * (theta - 20.0) ** 2

    costs = {9: tilt, 10: tilt}
    total, idx = nominal_brute_force(field, areas, cons, [None] * N_NODES, lengths, "fast", costs)
    n, outside = cons.samples(), float(field.max())
    best = int(np.argmin(total))
    result = solve(field, areas, cons, stick_costs=costs)
    assert result.energy == pytest.approx(total[best], rel=1e-9)
    assert np.array_equal(result.index, idx[:, best])
    assert not np.array_equal(solve(field, areas, cons).index, result.index)  # the costs are in the sum
    # the reported stick energies are the image's alone
    plain = [pair_energy_table(field, areas[PARENT[k]].xs(), areas[PARENT[k]].ys(), areas[k].xs(),
                               areas[k].ys(), n[k - 1], outside, lengths[k - 1]) for k in range(1, N_NODES)]
    image = [plain[k - 1][result.index[PARENT[k]], result.index[k]] for k in range(1, N_NODES)]
    assert np.allclose(result.stick_energy, image, rtol=1e-12)


def test_cost_terms_vanish_where_walking_goes():
    """Shank orientations in walking's range and ankles up to the walking rise cost nothing; a flat
    shank backwards costs a shank length, an ankle at knee height more than that."""
    lengths = body.stick_lengths_for_height(100.0)
    cost = shank_orientation_costs(lengths)[9]
    theta = np.array([SHANK_RANGE[0], 0.0, SHANK_RANGE[1], -90.0])
    assert np.allclose(cost(theta), [0, 0, 0, lengths[8]])
    sil = np.zeros((120, 60), bool)
    sil[20:101, 25:35] = True  # the lowest row, 100, is the ground
    assert ground_row(sil, np.array([30.0]), 10.0) == 100.0
    area = SearchArea((30.0, 60.0), 1.0, (41, 1))  # ankle candidates y = 60 … 100
    c = ankle_rise_costs([area] * N_NODES, 100.0, lengths, 100.0)[9].ravel()
    ys = area.ys()
    top = 100.0 - body.ANKLE_HEIGHT * 100 - 0.18 * (lengths[6] + lengths[8])
    assert np.all(c[ys >= top] == 0) and np.all(np.diff(c) <= 0)
    knee = SearchArea((30.0, 100.0 - body.ANKLE_HEIGHT * 100 - lengths[8]), 1.0, (1, 1))  # flat shank
    assert ankle_rise_costs([knee] * N_NODES, 100.0, lengths, 100.0)[9][0, 0] > lengths[8]


def test_shank_field_raises_only_thick_parts():
    """The shank field equals the potential where the silhouette is no thicker than two shanks."""
    pot = np.zeros((50, 50), np.float32)
    dist = np.zeros((50, 50), np.float32)
    dist[10, 10], dist[20, 20], dist[30, 30] = 5.0, 7.0, 20.0
    out = shank_field(pot, dist, 100.0)  # two shanks: distance up to 2 × 0.03 × 100 = 6
    wide = 2 * LIMB_HALF_WIDTH * 100.0
    assert out[10, 10] == 0 and out[20, 20] == pytest.approx((7 - wide) / wide) and out[30, 30] == 1


def with_dog(scene):
    """The scene with a pale dog-like ellipse on the ground behind the feet, painted only where the frame
    shows background (the legs pass in front of it), so it joins the person's silhouette at the feet."""
    h_px = scene.params.body_px
    frames = []
    for frame, nodes in zip(scene.frames, scene.nodes, strict=True):
        ground = float(nodes[[9, 10], 1].max()) + body.ANKLE_HEIGHT * h_px
        centre = (int(round(nodes[6, 0] - scene.params.direction * 0.12 * h_px)),
                  int(round(ground - 0.07 * h_px)))
        blob = np.zeros(frame.shape[:2], np.uint8)
        cv2.ellipse(blob, centre, (int(0.14 * h_px), int(0.07 * h_px)), 0, 0, 360, 255, -1)
        behind = np.abs(frame.astype(int) - scene.background.astype(int)).max(axis=2) < 10
        out = frame.copy()
        out[(blob > 0) & behind] = (235, 235, 245)
        frames.append(out)
    return dataclasses.replace(scene, frames=frames)


def test_dog_at_the_feet_keeps_knees_near_clean():
    """With a dog-like blob inside the silhouette at the feet, leg_plausibility keeps each knee within 6°
    of its clean accuracy (measured: about +5°) and better than the tracker without it (about +10°)."""
    clean = render_scene(SceneParams(n_frames=40))
    params = TrackerParams(leg_plausibility=True)
    ref = evaluate(track_scene(clean, params), clean)
    dog = with_dog(clean)
    on = evaluate(track_scene(dog, params), dog)
    off = evaluate(track_scene(dog, TrackerParams(leg_plausibility=False)), dog)
    for k in ("knee_flex_a", "knee_flex_b"):
        assert on.mae[k] <= ref.mae[k] + 6.0, (k, on.mae[k], ref.mae[k])
        assert on.mae[k] < off.mae[k], (k, on.mae[k], off.mae[k])
