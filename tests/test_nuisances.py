"""Tracking under the nuisances of issue #3: each leg starts on a limb of its own."""

from __future__ import annotations

import dataclasses

import pytest

from tracker.evaluation import evaluate, track_scene
from tracker.scene import SceneParams, all_nuisances, render_scene


@pytest.mark.parametrize("name", ["jpeg", "overground, all nuisances"])
def test_nuisances_hip_and_knee_within_six_degrees(name):
    """Issue #3: hip and knee flexion MAE ≤ 6° and no leg swaps under JPEG, and overground with noise,
    illumination, shadow, holes, distractors and JPEG together. Before the start checked its legs for
    sharing one limb, both started with both legs on the trailing limb (hip a 8.0° and 10.3°, 10 swaps
    each). (Not met yet: the leg-node median target of ≤ 3 px overground, about 5 px. The treadmill scene
    with all nuisances: tests/test_lost_leg.py.)"""
    base = SceneParams(n_frames=60)
    if name == "jpeg":
        scene = render_scene(dataclasses.replace(base, jpeg=True))
    else:
        scene = render_scene(all_nuisances(dataclasses.replace(base, mode="overground")))
    acc = evaluate(track_scene(scene), scene)
    assert acc.tracked == acc.frames
    assert acc.swaps == 0
    assert max(acc.mae.values()) <= 6.0, acc.mae
