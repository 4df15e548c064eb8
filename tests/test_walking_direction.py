"""The walking direction from the head's travel (walking_direction): synthetic tracks, a rendered walk
across the view, and the real clip from start frames where the fits alone chose the wrong direction."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_data
from test_tracking import track_noting_drop

from tracker.scene import SceneParams, render_scene
from tracker.sources import estimate_background, open_source
from tracker.tracking import Tracker, TrackerParams
from tracker.walking_direction import MIN_TRAVEL, direction_from_motion

HEIGHT = 70.0


def track(speed_px: float, n: int = 13, jitter: float = 1.5, seed: int = 0) -> np.ndarray:
    """Head positions (n, 2) travelling speed_px per frame with uniform jitter of ±jitter px."""
    rng = np.random.default_rng(seed)
    t = np.arange(n, dtype=float)
    return np.stack([40 + speed_px * t, np.full(n, 30.0)], axis=1) + rng.uniform(-jitter, jitter, (n, 2))


def test_travel_either_way_gives_its_sign():
    """Normal walking (1.2 m/s for 1.75 m: 0.69 heights a second, 25 fps) over half a second; slow
    walking (0.5 m/s: 0.29 heights a second) over the trial's full second."""
    for speed, n in ((0.69 * HEIGHT / 25, 13), (0.29 * HEIGHT / 25, 26)):
        for seed in range(20):
            assert direction_from_motion(track(speed, n, seed=seed), HEIGHT) == 1
            assert direction_from_motion(track(-speed, n, seed=seed), HEIGHT) == -1


def test_a_head_that_stays_tells_nothing():
    """A treadmill (or a camera following the person): ±1.5 px of jitter is no travel."""
    assert all(direction_from_motion(track(0.0, seed=s), HEIGHT) is None for s in range(50))
    # just under the bar, without jitter
    assert direction_from_motion(track(0.99 * MIN_TRAVEL * HEIGHT / 12, jitter=0.0), HEIGHT) is None
    assert direction_from_motion(track(1.01 * MIN_TRAVEL * HEIGHT / 12, jitter=0.0), HEIGHT) == 1


def test_frames_without_a_figure_are_skipped():
    heads = track(2.0, jitter=0.0)
    heads[[1, 4, 5]] = np.nan
    assert direction_from_motion(heads, HEIGHT) == 1
    assert direction_from_motion(heads[:2], HEIGHT) is None  # too few frames
    assert direction_from_motion(np.full((13, 2), np.nan), HEIGHT) is None


def test_a_walk_across_the_view_settles_the_trial_by_its_travel():
    """Overground to −x: the rightward hypothesis is dropped as soon as the trial has `settled` frames,
    and every result walks to −x."""
    scene = render_scene(SceneParams(n_frames=30, direction=-1, mode="overground"))
    tracker = Tracker(scene.background, scene.params.fps)
    results, dropped = track_noting_drop(tracker, scene.frames)
    assert dropped == tracker.settled
    assert len(results) == 30 and {r.direction for r in results} == {-1}


@pytest.fixture(scope="module")
def dogwalker():
    source = open_source(shared_data("weizmann_dogwalker"), 25.0)
    return estimate_background(source), [frame for _, frame in source]


@pytest.mark.parametrize("start", [5, 6])
def test_the_dog_walker_walks_right_from_every_start(dogwalker, start):
    """From these start frames the fits of the first second favoured walking left (knees bent forward
    for the rest of the clip) before the head's travel decided; he walks left to right."""
    background, frames = dogwalker
    results = list(Tracker(background, 25.0, TrackerParams()).run(frames[start:]))
    assert {r.direction for r in results} == {1}


def test_the_legs_colours_are_learnt_once_one_direction_is_left():
    """While both directions are tracked no figure is sure and the colour cut learns nothing; once the
    loser is dropped, the one figure left is, though the trial runs on: the front end learns the legs'
    colours from it, not only after the trial's second (a dog at the feet is cut from then on)."""
    scene = render_scene(SceneParams(n_frames=24, direction=-1, mode="overground"))
    tracker = Tracker(scene.background, scene.params.fps)
    learnt = []
    for frame in scene.frames:
        tracker.step(frame)
        learnt.append((len(tracker.hyps), tracker.trial is not None, tracker.front.legs.person.total))
    alone = [total for hyps, trial, total in learnt if hyps == 1 and trial]
    assert [total for hyps, _, total in learnt if hyps == 2] == [0.0] * (len(learnt) - len(alone))
    assert len(alone) >= 2 and alone[-1] > 0
