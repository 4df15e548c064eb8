"""Which leg is which after a crossing: the frame the fork exchanges the legs at, and the continuity cost
that decides between the two labellings."""

from __future__ import annotations

import numpy as np

from tracker.evaluation import evaluate, track_scene
from tracker.leg_continuity import continuity, exchange_frame, fork_frame, leg_prior
from tracker.leg_identity import NODE_SWAP
from tracker.scene import SceneParams, render_scene
from tracker.tracking import FrameResult, nan_result


def walking(n: int, jump_at: int | None = None) -> list[FrameResult]:
    """Results of a figure translating steadily, both knees and ankles moving apart at constant speed,
    predicted where they are; from jump_at on the fitted legs are exchanged (a wrong labelling), which
    the predictor has learnt by the frame after."""
    out = []
    for i in range(n):
        nodes = np.zeros((11, 2))
        nodes[:, 0] = 2.0 * i
        nodes[:, 1] = np.arange(11) * 10.0
        nodes[[7, 9], 0] += 1.5 * i  # leg a ahead of …
        nodes[[8, 10], 0] -= 1.5 * i  # … leg b, more every frame
        r = nan_result(i, i / 30.0, None, 1, "ok")
        exchanged = jump_at is not None and i >= jump_at
        r.nodes = nodes[NODE_SWAP] if exchanged else nodes
        r.predicted = r.nodes.copy() if exchanged and i > jump_at else nodes.copy()
        r.radii, r.prior_weight = np.full(11, 5.0), 0.5
        r.clinical = np.array([1.5 * i, 0.0, -1.5 * i, 0.0, 0.0])
        out.append(r)
    return out


def test_leg_prior_is_the_dp_prior_of_the_leg_nodes():
    r = walking(3)[2]
    assert leg_prior(r, r.predicted) == 0.0
    moved = r.predicted.copy()
    moved[9] += (3.0, 4.0)  # 5 px = one search radius: the prior costs its weight there
    assert np.isclose(leg_prior(r, moved), 0.5)
    moved[1] += 100.0  # the trunk is not the legs' business
    assert np.isclose(leg_prior(r, moved), 0.5)


def test_fork_frame_is_where_the_labelling_jumped():
    results = walking(8, jump_at=5)
    m, gain = fork_frame(results)
    r = results[5]
    assert m == 5 and gain > 0
    assert np.isclose(gain, leg_prior(r, r.nodes) - leg_prior(r, r.predicted))


def test_fork_frame_without_a_jump_is_the_closest_frame():
    results = walking(6)
    for r in results:
        r.clinical[[0, 2]] = (abs(r.index - 2) + 1.0, 0.0)  # thighs closest at frame 2
    m, gain = fork_frame(results)
    assert m == 2 and gain <= 0


def test_continuity_charges_a_labelling_for_its_jump():
    steady, jumped = walking(8), walking(8, jump_at=4)
    assert continuity(steady) == 0.0  # constant velocity: nothing to pay
    assert continuity(jumped) > 0.0
    # the cost is that of the jump frames alone: once exchanged, the legs move steadily again
    assert np.isclose(continuity(jumped), continuity(jumped[:6]))


def test_exchange_frame_finds_the_jump_of_a_wrong_labelling():
    assert exchange_frame(walking(10, jump_at=6)) == 6
    assert exchange_frame(walking(10)) is None
    noisy = walking(10)
    for r in noisy[4:6]:  # a misfit: the legs jump out and back, exchanged or not
        r.nodes = r.nodes.copy()
        r.nodes[[7, 9], 0] -= 6.0
    assert exchange_frame(noisy) is None


def test_a_crossing_inside_the_direction_trial_keeps_the_legs_apart():
    """Seed 0 with silhouette holes: the legs crossed at frame 11, inside the first second's direction
    trial (no fork there), and were taken the wrong way round (11 swapped frames, hip MAE 8.3°)."""
    scene = render_scene(SceneParams(n_frames=60, seed=0, holes=True))
    acc = evaluate(track_scene(scene), scene)
    assert acc.swaps == 0
    assert max(acc.mae.values()) <= 6.0, acc.mae


def test_a_crossing_bounced_by_the_fit_is_relabelled():
    """Seed 2's clean scene: at frame 46 the fit put the two legs on each other's limbs where the shanks
    overlap after the thighs crossed, and the tracker kept that labelling for the rest of the run (14
    swapped frames, hip MAE 9.6°) when the fork was taken at the closest-thigh frame."""
    scene = render_scene(SceneParams(n_frames=60, seed=2))
    acc = evaluate(track_scene(scene), scene)
    assert acc.swaps == 0
    assert max(acc.mae.values()) <= 6.0, acc.mae
