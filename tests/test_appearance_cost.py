"""The shanks' colour cost (appearance_cost): its per-pixel fraction f, the models' separability, the
field the DP gets, what the models learn from a fit, and a rendered dog inside the silhouette."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from test_leg_appearance import DOG, JEANS, H, paint  # the legs-and-dog frames, one painter

from tracker import appearance_cost as ac
from tracker.evaluation import evaluate, track_scene
from tracker.frontend import FrontEndParams
from tracker.leg_appearance import LegAppearance, bin_index
from tracker.scene import SceneParams, render_scene
from tracker.tracking import Tracker, TrackerParams

GREEN = (40, 200, 40)  # a colour neither model sees


def ycc_of(bgr) -> np.ndarray:
    return cv2.cvtColor(np.uint8([[bgr]]), cv2.COLOR_BGR2YCrCb)[0, 0]


def pixels(bgr, n: int, seed: int) -> np.ndarray:
    """n noisy YCrCb pixels of one BGR colour, as bins."""
    rng = np.random.default_rng(seed)
    bgr = np.clip(np.array(bgr, float) + rng.normal(0, 4, (n, 1, 3)), 0, 255).astype(np.uint8)
    return bin_index(cv2.cvtColor(bgr, cv2.COLOR_BGR2YCrCb)[:, 0])


def models(person=JEANS, other=DOG) -> LegAppearance:
    m = LegAppearance()
    m.person.add(pixels(person, 400, 1))
    m.other.add(pixels(other, 400, 2))
    return m


def brute_f(m: LegAppearance, b: int) -> float:
    """f of one bin from its definition: the smoothed densities of the two models, the uniform floor."""
    do = m.other.smoothed()[b] / m.other.counts.sum()
    dp = m.person.smoothed()[b] / m.person.counts.sum()
    return max(0.0, do - dp) / (do + dp + 1.0 / m.other.counts.size)


def test_f_is_zero_on_the_persons_colour_near_one_on_the_others_and_zero_on_unseen_colours():
    m = models()
    f = ac.other_fraction(m)
    for colour, lo, hi in ((JEANS, 0.0, 0.0), (DOG, 0.95, 1.0), (GREEN, 0.0, 0.0)):
        b = int(bin_index(ycc_of(colour)[None])[0])
        assert lo <= f[b] <= hi, (colour, f[b])
        assert f[b] == pytest.approx(brute_f(m, b), abs=1e-12)
    assert np.all((f >= 0) & (f <= 1))


def test_separability_follows_how_far_apart_the_models_are():
    same = models()
    same.other.counts = same.person.counts.copy()
    assert ac.separability(same) == 0.0  # one distribution: nothing to tell apart
    assert ac.separability(models(JEANS, JEANS)) < 0.01  # two samples of one colour
    assert ac.separability(models(JEANS, DOG)) >= 0.95
    half = models()  # the other's pixels half the person's colour: only its other half is told apart
    half.other.counts = half.other.counts + models(JEANS, JEANS).other.counts
    assert ac.separability(half) == pytest.approx(0.5 * ac.separability(models()), abs=0.03)


def synthetic() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(YCrCb frame, silhouette, dog mask, soles/shoes mask, nodes): a standing figure (hip (50, 50), knees
    y 75, ankles y 96) in jeans with shoes, and a white dog behind the rear leg touching it."""
    frame, legs, shoes, dog = paint(120, 97, 64, ((30, 88), (16, 7)))
    nodes = np.zeros((11, 2))
    nodes[:7] = [[50, 5], [50, 17], [50, 30], [50, 30], [50, 45], [50, 45], [50, 50]]
    nodes[7:] = [[47, 75], [53, 75], [47, 96], [53, 96]]
    sil = (legs | shoes | dog) > 0
    return cv2.cvtColor(frame, cv2.COLOR_BGR2YCrCb), sil, dog > 0, shoes > 0, nodes


def trained_cost() -> ac.AppearanceCost:
    cost = ac.AppearanceCost()
    ycc, sil, _, _, nodes = synthetic()
    for _ in range(5):
        cost.learn(ycc, nodes, H, 1, sil, None)
    return cost


def test_the_leftover_is_the_dog_without_the_legs_shoes_or_soles():
    _, sil, dog, shoes, nodes = synthetic()
    rest = ac.leftover(nodes, H, 1, sil, None)
    legs = sil & ~dog & ~shoes
    assert not (rest & (legs | shoes)).any()
    assert rest.sum() >= 0.5 * dog.sum()  # the dog less its edge, the soles' band and the rear shoe
    assert rest.max(axis=1).nonzero()[0].max() < 104 - ac.SOLE * H  # nothing in the soles' band


def test_the_models_learn_the_legs_and_the_dog_and_a_missed_leg_is_not_the_other():
    cost = trained_cost()
    assert cost.ready(H) and cost.strength(H) >= 0.95
    jeans = int(bin_index(ycc_of(JEANS)[None])[0])
    before = cost.models.other.counts[jeans]
    ycc, sil, _, _, nodes = synthetic()
    missed = nodes.copy()
    missed[[8, 10], 0] += 25  # the fit put leg b 25 px in front: the real leg b lies in the leftover
    for _ in range(10):
        cost.learn(ycc, missed, H, 1, sil, None)
    assert cost.models.other.counts[jeans] <= before  # jeans are the person's: never learnt as the other
    assert ac.other_fraction(cost.models)[jeans] == 0.0


def test_no_cost_before_the_models_are_ready_nor_on_gray_frames():
    ycc, sil, dog, _, nodes = synthetic()
    potential = np.random.default_rng(0).random(sil.shape).astype(np.float32)
    fresh = ac.AppearanceCost()
    assert fresh.stick_potentials(potential, None, ycc, sil, nodes, H) is None
    person_only = ac.AppearanceCost()
    for _ in range(5):  # no dog: nothing left over to learn as the other
        person_only.learn(ycc, nodes, H, 1, sil & ~dog, None)
    assert person_only.models.other.total == 0 and not person_only.ready(H)
    base = {9: potential}
    assert person_only.stick_potentials(potential, base, ycc, sil, nodes, H) is base
    assert trained_cost().stick_potentials(potential, base, None, sil, nodes, H) is base


def test_the_shanks_field_is_the_potential_plus_lambda_f_on_the_silhouette_below_mid_thigh():
    """Brute force per pixel: P + s·P_max·f(colour) on silhouette pixels from the mid-thigh row down,
    capped at P_max; P itself above that row, off the silhouette, and for every stick but the shanks."""
    cost = trained_cost()
    ycc, sil, _, _, nodes = synthetic()
    potential = np.random.default_rng(1).random(sil.shape).astype(np.float32)
    potential[0, 0] = 1.0
    fields = cost.stick_potentials(potential, None, ycc, sil, nodes, H)
    assert set(fields) == set(ac.COST_STICKS) == {9, 10} and fields[9] is fields[10]
    s, top = ac.separability(cost.models), ac.mid_thigh_row(nodes)
    assert top == 62.5
    want = potential.astype(np.float64).copy()
    for r, c in zip(*np.nonzero(sil), strict=True):
        if r >= top:
            b = int(bin_index(ycc[r, c][None])[0])
            want[r, c] = min(1.0, want[r, c] + s * brute_f(cost.models, b))
    np.testing.assert_allclose(fields[9], want, atol=1e-6)
    _, _, dog, _, _ = synthetic()
    jeans = sil & ~dog
    assert np.array_equal(fields[9][jeans], potential[jeans])  # the legs' own colour costs nothing
    raised = fields[9][dog] - potential[dog]
    assert np.mean(raised >= 0.9 * np.minimum(s, 1.0 - potential[dog])) >= 0.9  # the dog nearly λ


# ---------------------------------------------------------------- rendered scenes

TARGET = 6.0  # degrees: issue #3's hip/knee MAE bound for a scene with nuisances (4° for a clean one)


def with_white_dog(scene, i: int) -> np.ndarray:
    """Frame i of a scene with a white blob (0.32 × 0.12 body heights) at shank height 0.12 heights
    behind the feet, drawn behind the person."""
    h = scene.params.body_px
    frame = scene.frames[i].copy()
    m = np.zeros(frame.shape[:2], np.uint8)
    cx = float(np.mean(scene.nodes[i, [9, 10], 0])) - 0.12 * h
    cv2.ellipse(m, (int(cx), int(scene.params.ground_y - 0.09 * h)), (int(0.16 * h), int(0.06 * h)), 0, 0,
                360, 255, -1)
    m[scene.masks[i]] = 0  # behind the person
    frame[m > 0] = DOG
    return frame


@pytest.fixture(scope="module")
def scene_and_clean():
    scene = render_scene(SceneParams(n_frames=45))
    results = track_scene(scene)
    return scene, evaluate(results, scene), results


def test_a_clean_scene_is_tracked_bit_for_bit_as_without_the_cost(scene_and_clean):
    """No other foreground: the other model never gets ready and every figure is the same."""
    scene, _, on = scene_and_clean
    off = track_scene(scene, TrackerParams(appearance_cost=False))
    assert TrackerParams().appearance_cost
    assert len(on) == len(off)
    for a, b in zip(on, off, strict=True):
        assert np.array_equal(a.nodes, b.nodes) and a.energy == b.energy


def test_a_white_dog_inside_the_silhouette_keeps_the_shanks_with_the_cost(scene_and_clean):
    """A white blob (0.32 × 0.12 body heights) at shank height always 0.12 heights behind the feet, merged
    into the silhouette, with the colour cut off so that it stays there (as the dog-walker's dog, whose
    pixels behind the jeans are mixtures the cut leaves): with the cost the scene meets the nuisance
    target (every hip/knee MAE ≤ TARGET, no legs swap); without it the shanks go onto the dog and it
    does not (MAE 10–17° and 14 swaps when written). The colour cost alone is tested: the legs'
    plausibility terms are off (with them on, the default, this scene measured 6.2° and 2 swaps with the
    cost, 17 swaps without: the dog behind the shank makes the true shank's foreground look thick)."""
    scene, clean, _ = scene_and_clean
    frames = [with_white_dog(scene, i) for i in range(len(scene.frames))]

    def accuracy(on: bool):
        params = TrackerParams(front=FrontEndParams(colour_cut=False), appearance_cost=on,
                               leg_plausibility=False)
        return evaluate(list(Tracker(scene.background, scene.params.fps, params, direction=1).run(frames)),
                        scene)

    with_cost, without = accuracy(True), accuracy(False)
    assert with_cost.tracked == with_cost.frames and with_cost.swaps == 0
    assert max(with_cost.mae.values()) <= TARGET, (with_cost.mae, clean.mae)
    assert max(without.mae.values()) > TARGET or without.swaps > 0, without.mae  # the dog does pull


# ---------------------------------------------------------------- per-frame work against its old formulation

def old_leftover(nodes, height, direction, silhouette, others):
    """leftover as it was computed on the whole frame (before leftover_box)."""
    from tracker.leg_appearance import window
    from tracker.person_identity import FOOT_LENGTH, PersonPrior

    mask = silhouette if others is None else silhouette | others
    near = np.zeros(mask.shape, bool)
    rows, cols = window([PersonPrior(nodes, np.zeros(len(nodes)), height, direction)], mask.shape,
                        ac.mid_thigh_row(nodes))
    near[rows, cols] = True
    below = np.nonzero(mask[rows, cols].any(axis=1))[0]
    if below.size:
        near[max(rows.start, rows.start + int(below[-1]) - int(np.ceil(ac.SOLE * height))):] = False
    legs = np.zeros(mask.shape, np.uint8)
    width = max(1, int(np.ceil(2 * (ac.LIMB_HALF_WIDTH + ac.SLACK) * height)))
    for u, v in ac.LEG_BONES:
        cv2.line(legs, ac.pixel(nodes[u]), ac.pixel(nodes[v]), 1, width)
    foot = np.array([direction * FOOT_LENGTH * height, 0.0])
    for ankle in (9, 10):
        heel, toe = nodes[ankle] - ac.HEEL * foot, nodes[ankle] + (1 - ac.HEEL) * foot
        cv2.line(legs, ac.pixel(heel), ac.pixel(toe), 1,
                 max(1, int(np.ceil(2 * (ac.FOOT_HALF_HEIGHT + ac.SLACK) * height))))
    return cv2.erode((mask & near & (legs == 0)).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0


def old_learn(models: LegAppearance, ycc, nodes, height, direction, silhouette, others) -> None:
    """AppearanceCost.learn as it was: full-frame masks, the person's typical level from the full sort."""
    from tracker.leg_appearance import MIN_PIXELS, thigh_cores
    from tracker.person_identity import PersonPrior

    if ycc is None or not np.isfinite(nodes).all():
        return
    core = silhouette & (thigh_cores(PersonPrior(nodes, np.zeros(len(nodes)), height, direction),
                                     silhouette.shape) > 0)
    if core.any():
        models.person.add(bin_index(ycc[core]))
    if models.person.total < MIN_PIXELS * height * height:
        return
    bins = bin_index(ycc[old_leftover(nodes, height, direction, silhouette, others)])
    bins = bins[models.person.density()[bins] < models.person.typical()]
    if bins.size:
        models.other.add(bins)


def old_stick_potentials(models: LegAppearance, was_ready: bool, potential, base, ycc, silhouette, predicted,
                         height):
    """stick_potentials as it was: the whole frame's cost field, f and s recomputed on every call."""
    ready = was_ready or models.ready(height)
    strength = ac.separability(models) if ready and ycc is not None else 0.0
    if not strength > 0:
        return base, ready
    f = np.zeros(silhouette.shape, np.float32)
    r0 = min(max(0, int(np.ceil(ac.mid_thigh_row(predicted)))), silhouette.shape[0])
    rows, cols = np.nonzero(silhouette[r0:])
    f[rows + r0, cols] = ac.other_fraction(models)[bin_index(ycc[rows + r0, cols])]
    outside = float(potential.max())
    out, made = dict(base or {}), {}
    for k in ac.COST_STICKS:
        src = out.get(k, potential)
        if id(src) not in made:
            made[id(src)] = np.minimum(outside, src + np.float32(strength * outside) * f).astype(np.float32)
        out[k] = made[id(src)]
    return out, ready


def bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a).tobytes()


def test_bins_by_shifts_equal_the_division_formula():
    """bin_index takes uint8 pixels by shifts: the same bins as q = v · n // 256 per channel."""
    from tracker.leg_appearance import BINS

    def by_division(px: np.ndarray) -> np.ndarray:
        q = [px[..., c].astype(np.int32) * n // 256 for c, n in enumerate(BINS)]
        return (q[0] * BINS[1] + q[1]) * BINS[2] + q[2]

    rng = np.random.default_rng(0)
    every = np.zeros((3 * 256, 3), np.uint8)  # every value of every channel, the others 0
    for c in range(3):
        every[c * 256:(c + 1) * 256, c] = np.arange(256)
    for px in (every, rng.integers(0, 256, (100000, 3)).astype(np.uint8), np.zeros((0, 3), np.uint8),
               rng.integers(0, 256, (7, 5, 3)).astype(np.uint8)):
        assert np.array_equal(bin_index(px), by_division(px))
    assert np.array_equal(bin_index(every.astype(np.int64)), by_division(every))  # not uint8: the formula


TIE = ((2 * 32 + 5) * 32 + 5, (2 * 32 + 20) * 32 + 20, (2 * 32 + 21) * 32 + 20)  # bins (Y, Cr, Cb) 2,5,5 …


def test_typical_level_equals_the_models_full_sort(monkeypatch):
    """Random decayed models, a third with a tie of equal densities and unequal counts (a bin of 2 alone
    and two Cr neighbours of 1 blur to the same density), and models whose mass reaches 0.9 exactly at a
    group's end, one of them such a tie (there the model's own sort decides): the level found among the
    seen bins is the model's own."""
    from tracker.leg_appearance import ColourModel

    fallbacks = []
    full_sort = ColourModel._typical_by_full_sort

    def counted(self, mass=0.9):
        fallbacks.append(1)
        return full_sort(self, mass)

    monkeypatch.setattr(ColourModel, "_typical_by_full_sort", counted)
    rng = np.random.default_rng(3)
    models = []
    for trial in range(300):
        m = ColourModel()
        for _ in range(int(rng.integers(1, 6))):
            spread = int(rng.integers(1, 8192))
            scale = int(rng.integers(1, 8192 // spread + 1))
            m.add(rng.integers(0, spread, int(rng.integers(1, 60))) * scale)
        if trial % 3 == 0:
            counts = m.counts.copy()
            counts[[TIE[0], TIE[1], TIE[2]]] += [2.0, 1.0, 1.0]
            m.counts = counts
        models.append(m)
    for counts in ({1000: 9.0, 5000: 1.0},  # 0.9 exactly at the end of the first group
                   {TIE[0]: 4.5, TIE[1]: 2.25, TIE[2]: 2.25, 7000: 1.0}):  # … at the end of a tie
        m = ColourModel()
        m.counts = np.zeros(m.counts.size)
        for b, c in counts.items():
            m.counts[b] = c
        models.append(m)
    decided = 0
    for m in models:
        want = full_sort(m, 0.9)
        m._typical = None
        before = len(fallbacks)
        assert m.typical(0.9) == want
        decided += len(fallbacks) == before
    assert decided >= 300 and len(fallbacks) == len(models) - decided >= 2


def dog_frames(n: int = 24):
    """(scene, YCrCb frames, silhouettes, others) of a rendered walk with a white blob at the feet merged
    into the silhouette (as test_a_white_dog…), through the front end without the colour cut."""
    from tracker.frontend import FrontEnd

    scene = render_scene(SceneParams(n_frames=n, distractors=True))
    front = FrontEnd(scene.background, FrontEndParams(colour_cut=False))
    out = []
    for i in range(len(scene.frames)):
        r = front.process(with_white_dog(scene, i))
        out.append((r.ycc, r.silhouette, r.others))
    return scene, out


def test_learning_and_the_shanks_fields_equal_their_old_formulation_bit_for_bit():
    """Frame by frame on a rendered walk with a dog at the feet (the true figure as the fit, some frames a
    misfitted one, some near the frame's edges): the same colour counts after every frame, and the same
    shank fields, with and without base fields (one holding −0 and values above P_outside)."""
    scene, frames = dog_frames()
    h = scene.params.body_px
    new, old = ac.AppearanceCost(), LegAppearance()
    was_ready, rng = False, np.random.default_rng(5)
    potential = rng.random(frames[0][1].shape).astype(np.float32)
    odd = potential.copy()
    odd[:5] = -0.0
    odd[5:9] = 2.0
    for i, (ycc, sil, others) in enumerate(frames):
        nodes = scene.nodes[i].copy()
        if i % 5 == 3:
            nodes[[8, 10], 0] += 25  # a misfit: a leg in the leftover
        if i % 7 == 6:
            nodes += [[-nodes[:, 0].min() + 2, 0]]  # the figure at the left edge: the window is clipped
        new.learn(ycc, nodes, h, 1, sil, others)
        old_learn(old, ycc, nodes, h, 1, sil, others)
        for a, b in ((new.models.person, old.person), (new.models.other, old.other)):
            assert bits(a.counts) == bits(b.counts), i
        assert np.array_equal(ac.leftover(nodes, h, 1, sil, others), old_leftover(nodes, h, 1, sil, others))
        for base in (None, {9: odd}):
            got = new.stick_potentials(potential, base, ycc, sil, nodes, h)
            want, ready = old_stick_potentials(old, was_ready, potential, base, ycc, sil, nodes, h)
            assert (got is base) == (want is base)
            if got is not base:
                assert set(got) == set(want) and all(bits(got[k]) == bits(want[k]) for k in want), i
        was_ready = ready
    assert new.strength(h) > 0 and old.other.total > 0  # the dog was learnt and the cost was on


def test_leftover_equals_the_whole_frame_formulation_near_every_edge():
    _, sil, dog, _, nodes = synthetic()
    others = np.zeros_like(sil)
    others[100:, :20] = True
    rng = np.random.default_rng(2)
    for _ in range(60):
        moved = nodes + rng.uniform(-70, 70, 2)
        for d in (1, -1):
            for other in (others, None):
                want = old_leftover(moved, H, d, sil, other)
                assert np.array_equal(ac.leftover(moved, H, d, sil, other), want)
