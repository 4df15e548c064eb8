"""The colour cut at the legs: what touches the legs in another colour is cut, the legs and shoes stay."""

from __future__ import annotations

import cv2
import numpy as np

from tracker.leg_appearance import LegAppearance, bin_index
from tracker.person_identity import PersonPrior
from tracker.silhouette import without

H = 100.0  # the person's height (px) in these frames
JEANS = (190, 140, 120)  # BGR: light blue jeans
DOG = (235, 235, 235)  # a white dog
SHOE = (40, 40, 40)


def prior() -> PersonPrior:
    """A standing figure: hip (50, 50), knees at y 75, ankles at y 98, walking to +x."""
    nodes = np.zeros((11, 2))
    nodes[:7] = [[50, 5], [50, 17], [50, 30], [50, 30], [50, 45], [50, 45], [50, 50]]
    nodes[7:] = [[47, 75], [53, 75], [47, 98], [53, 98]]
    return PersonPrior(nodes, np.full(11, 3.0), H, 1)


def paint(width: int, leg_bottom: int, shoe_toe: int, dog: tuple | None
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(BGR frame, legs, shoes, dog masks as uint8) of a 110-row frame: legs in jeans from the hip row 50
    down to leg_bottom (columns 44–56), shoes below them to column shoe_toe, and a white dog (ellipse
    centre and half-axes, or None) behind the legs and shoes."""
    frame = np.full((110, width, 3), 128, np.uint8)
    legs = np.zeros((110, width), np.uint8)
    cv2.rectangle(legs, (44, 50), (56, leg_bottom), 255, -1)
    shoes = np.zeros_like(legs)
    cv2.rectangle(shoes, (44, leg_bottom + 1), (shoe_toe, 103), 255, -1)
    dogs = np.zeros_like(legs)
    if dog is not None:
        cv2.ellipse(dogs, dog[0], dog[1], 0, 0, 360, 255, -1)
        dogs[(legs > 0) | (shoes > 0)] = 0
    for mask, colour in ((legs, JEANS), (shoes, SHOE), (dogs, DOG)):
        frame[mask > 0] = colour
    return frame, legs, shoes, dogs


def frame_with(dog_at: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(YCrCb frame, legs mask, shoes mask, dog mask): two legs and shoes; a dog whose body ends at column
    dog_at (it touches the rear leg when dog_at ≥ 44), None for no dog."""
    rng = np.random.default_rng(dog_at or 0)
    frame, legs, shoes, dog = paint(100, 98, 62, None if dog_at is None else ((dog_at - 12, 92), (12, 8)))
    noisy = np.clip(frame + rng.normal(0, 4, frame.shape), 0, 255).astype(np.uint8)
    return cv2.cvtColor(noisy, cv2.COLOR_BGR2YCrCb), legs > 0, shoes > 0, dog > 0


def trained() -> LegAppearance:
    """Models after five frames with the dog apart from the legs (cut off by the person's region)."""
    model = LegAppearance()
    for _ in range(5):
        ycc, legs, shoes, dog = frame_with(30)
        model.learn(ycc, prior(), legs | shoes, dog)
    return model


def test_nothing_is_cut_before_both_models_have_seen_enough():
    model = LegAppearance()
    ycc, legs, shoes, _ = frame_with(None)
    for _ in range(5):
        model.learn(ycc, prior(), legs | shoes, np.zeros_like(legs))
    assert not model.ready(H) and model.foreign(ycc, prior()) is None  # no other: nothing to tell apart


def test_a_dog_touching_the_legs_is_cut_and_the_legs_and_shoes_stay():
    model = trained()
    ycc, legs, shoes, dog = frame_with(50)  # the dog now reaches under the legs
    cut = model.foreign(ycc, prior())
    assert cut is not None
    assert (cut & dog).sum() >= 0.9 * dog.sum()
    assert not (cut & legs).any() and not (cut & shoes).any()


def test_legs_cut_off_by_a_poor_prediction_do_not_dilute_the_other_model():
    """Ten frames whose `others` hold the legs beside the dog (poor predictions leave the legs outside
    the region), while a white hand crosses the thighs: only colours untypical of the person are
    learnt as the other's, so the dog's white stays far likelier there and is still cut."""
    model = trained()
    ycc, legs, shoes, dog = frame_with(30)
    hand = ycc.copy()
    hand[60, 44:57] = cv2.cvtColor(np.uint8([[DOG]]), cv2.COLOR_BGR2YCrCb)[0, 0]
    for _ in range(10):
        model.learn(hand, prior(), legs | shoes, dog | legs)
    ycc, legs, shoes, dog = frame_with(50)
    jeans = bin_index(ycc[legs])
    assert np.median(model.other.density()[jeans] / model.person.density()[jeans]) < 0.1  # hardly learnt
    cut = model.foreign(ycc, prior())
    assert (cut & dog).sum() >= 0.9 * dog.sum() and not (cut & legs).any()


def test_without_removes_the_excluded_piece_and_its_rim():
    mask = np.zeros((40, 40), np.uint8)
    mask[5:35, 18:24] = 255  # a leg
    mask[25:35, 4:18] = 255  # a blob touching it
    exclude = np.zeros((40, 40), bool)
    exclude[26:34, 5:17] = True  # the blob's colour found one pixel inside its edge
    out = without(mask, exclude)
    assert not out[25:35, 4:17].any()  # the rim goes with the blob
    assert (out[5:35, 18:24] > 0).mean() >= 0.95  # the leg stays
