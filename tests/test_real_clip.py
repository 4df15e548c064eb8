"""Real footage: the Weizmann dog-walker clip against hand-annotated truth, and the rendered checks of
what real footage needs: identity against distractors and a dog at the feet, scale, camera shake,
entering and leaving the frame."""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import shared_data

import stickgait
from analysis.cycles import swing_peak_and_hip_range
from analysis.gait import analyse_table
from recorders.poses_csv import PosesCsv, read_poses
from tracker.annotated_truth import node_errors, read_truth
from tracker.evaluation import evaluate, track_scene
from tracker.frontend import FrontEndParams
from tracker.scene import SceneParams, render_scene, write_scene
from tracker.sources import estimate_background, open_source
from tracker.tracking import Tracker, TrackerParams

TRUTH = Path(__file__).parent / "data" / "dogwalker_truth.csv"
FPS = 25.0  # the clip's frame rate (data README)
# Node tolerance on the clip: the annotation's repeatability (3 px: blind re-annotation of three frames
# differed by 1.1 px on average, 2.2 px at most) plus 10 % of the body height for what a stick figure
# cannot match at 70 px tall (its hip is one node for two hip joints; knees and ankles sit on a
# silhouette whose legs are 5–7 px wide).
ANNOTATION_PX = 3.0
MODEL_MARGIN = 0.10
ANGLES = ("hip_flex_a", "knee_flex_a", "hip_flex_b", "knee_flex_b")


# ---------------------------------------------------------------- the real clip

@pytest.fixture(scope="module")
def dogwalker():
    folder = shared_data("weizmann_dogwalker")
    source = open_source(folder, FPS)
    background = estimate_background(source)
    results = list(Tracker(background, source.fps).run(frame for _, frame in source))
    return results, read_truth(TRUTH)


def test_truth_covers_the_clip():
    truth = read_truth(TRUTH)
    assert len(truth) >= 12 and min(truth) <= 5 and max(truth) >= 48
    for nodes in truth.values():  # head, neck, hip, knees and ankles annotated on every frame
        assert np.isfinite(nodes[[0, 1, 6, 7, 8, 9, 10]]).all()


def test_every_frame_is_tracked(dogwalker):
    results, _ = dogwalker
    assert [r.index for r in results] == list(range(54))
    assert all(r.status != "lost" and np.isfinite(r.nodes).all() for r in results)
    assert {r.direction for r in results} == {1}  # he walks left to right


@pytest.mark.xfail(strict=True, reason="1 of the 54 frames is low_confidence (a poor fit around the dog)")
def test_every_frame_is_ok(dogwalker):
    results, _ = dogwalker
    assert all(r.status == "ok" for r in results)


def clip_errors(dogwalker):
    results, truth = dogwalker
    return node_errors({r.index: r.nodes for r in results}, truth)


def test_trunk_knees_and_elbows_within_tolerance(dogwalker):
    """Median errors of head, neck, hip, knees and elbows within the annotation's uncertainty plus the
    stated model margin; legs scored with the one a/b labelling that is best over the whole clip."""
    errors = clip_errors(dogwalker)
    tol = ANNOTATION_PX + MODEL_MARGIN * errors.height
    for group in ("head", "neck", "hip", "knees", "elbows"):
        assert np.median(errors.group(group)) <= tol, (group, np.median(errors.group(group)), tol)


def test_ankles_within_tolerance(dogwalker):
    """The ankles too, now that the dog is cut by colour once it has been seen beside the legs (median
    10 px before: the shanks were pulled onto the dog)."""
    errors = clip_errors(dogwalker)
    tol = ANNOTATION_PX + MODEL_MARGIN * errors.height
    assert np.median(errors.group("ankles")) <= tol, (np.median(errors.group("ankles")), tol)


def leg_labels(results, truth: dict, apart: float) -> str:
    """Per annotated frame whose two legs' knees and ankles are more than `apart` px apart in all: "1"
    where the tracked leg a lies on the annotated leg 1, "2" where it lies on leg 2."""
    out = ""
    for f, n in sorted(truth.items()):
        if np.linalg.norm(n[7] - n[8]) + np.linalg.norm(n[9] - n[10]) <= apart:
            continue
        fit = results[f].nodes
        same = np.linalg.norm(fit[[7, 9]] - n[[7, 9]], axis=1).sum() + \
            np.linalg.norm(fit[[8, 10]] - n[[8, 10]], axis=1).sum()
        swap = np.linalg.norm(fit[[7, 9]] - n[[8, 10]], axis=1).sum() + \
            np.linalg.norm(fit[[8, 10]] - n[[7, 9]], axis=1).sum()
        out += "1" if same < swap else "2"
    return out


def test_each_leg_keeps_its_identity(dogwalker):
    """Where the annotated legs are clearly apart (knee and ankle gaps over 0.3 body heights in all), leg
    a lies on the same annotated leg in every frame."""
    results, truth = dogwalker
    labels = leg_labels(results, truth, 0.3 * clip_errors(dogwalker).height)
    assert len(labels) >= 6 and len(set(labels)) == 1, labels


@pytest.mark.xfail(strict=True, reason="leg b's mean cycle has a hip range of 56° (30–55), the thigh's "
                   "own swing (58° against the run's median trunk); the annotation's thighs (hip at the "
                   "shirt hem) swing 68–70° from the vertical: for this walker the 55° ceiling is tight")
def test_the_report_finds_a_plausible_cycle_per_leg(dogwalker, tmp_path):
    """Issue #6: the report finds a complete gait cycle per leg with physiologically plausible curves:
    the mean cycle's knee flexion peak in swing (after its mean toe off) 45–75°, hip range 30–55°."""
    results, _ = dogwalker
    path = tmp_path / "run.poses.csv"
    with PosesCsv(path) as sink:
        for r in results:
            sink.write(r)
    gait = analyse_table(read_poses(path), {"fps": FPS})
    for leg in "ab":
        assert gait.cycles[leg].n_used >= 1, (leg, [(e.leg, e.kind, e.frame) for e in gait.events])
        peak, hip = swing_peak_and_hip_range(gait.cycles[leg], leg)
        assert 45 <= peak <= 75 and 30 <= hip <= 55, (leg, peak, hip)


@pytest.mark.xfail(strict=True, reason="wrists (median ~13 px) are put on the trunk")
def test_wrists_within_tolerance(dogwalker):
    errors = clip_errors(dogwalker)
    tol = ANNOTATION_PX + MODEL_MARGIN * errors.height
    assert np.median(errors.group("wrists")) <= tol


# ---------------------------------------------------------------- identity: distractors and a dog

@pytest.fixture(scope="module")
def clean_scene():
    scene = render_scene(SceneParams(n_frames=45))
    return scene, evaluate(track_scene(scene), scene)


def overlaid(scene, draw) -> list[np.ndarray]:
    """The scene's frames with something drawn over each (draw(frame, i) edits a copy)."""
    out = []
    for i, frame in enumerate(scene.frames):
        frame = frame.copy()
        draw(frame, i)
        out.append(frame)
    return out


def same_accuracy(acc, ref, degrees: float = 1.0) -> None:
    """Every hip/knee MAE within `degrees` of the reference run's, and no leg swaps."""
    assert acc.tracked == acc.frames and acc.swaps == 0
    for k in ANGLES:
        assert acc.mae[k] <= ref.mae[k] + degrees, (k, acc.mae, ref.mae)


def test_a_larger_blob_elsewhere_does_not_take_the_persons_place(clean_scene):
    """A blob larger than the person appears away from him for 20 frames: largest-blob selection would
    jump to it; the tracker keeps the person (IoU with the true mask) and reports the blob as other."""
    scene, ref = clean_scene

    def box(frame, i):
        if 15 <= i < 35:
            cv2.rectangle(frame, (4, 20), (60, 230), (20, 200, 20), -1)

    frames = overlaid(scene, box)
    assert 57 * 211 > scene.masks[20].sum()  # the box is the larger blob
    results = list(Tracker(scene.background, scene.params.fps).run(frames))
    for r, mask in zip(results, scene.masks, strict=True):
        assert (r.front.silhouette & mask).sum() / (r.front.silhouette | mask).sum() >= 0.9
    assert all(r.front.others[100, 30] and r.flags["other_foreground"] for r in results[15:35])
    same_accuracy(evaluate(results, scene), ref)


def test_a_dog_touching_the_feet_is_mostly_cut_off(clean_scene):
    """A white blob (0.2 × 0.1 body heights) always touching the trailing foot: the person's region,
    predicted from the last fits, cuts most of it; the angles stay as on the clean scene."""
    scene, ref = clean_scene
    h, dogs = scene.params.body_px, []

    def dog(frame, i):
        ankles = scene.nodes[i, [9, 10], 0]
        cx = ankles.min() - 0.11 * h
        m = np.zeros(frame.shape[:2], np.uint8)
        cv2.ellipse(m, (int(cx), int(scene.params.ground_y - 0.05 * h)), (int(0.1 * h), int(0.05 * h)), 0, 0,
                    360, 255, -1)
        frame[m > 0] = 235
        dogs.append((m > 0) & ~scene.masks[i])
        touching = cv2.dilate(m, np.ones((3, 3), np.uint8)) > 0
        assert (touching & scene.masks[i]).any()

    frames = overlaid(scene, dog)
    results = list(Tracker(scene.background, scene.params.fps).run(frames))
    kept = [(r.front.silhouette & d).sum() / d.sum() for r, d in zip(results, dogs, strict=True)]
    assert np.median(kept[5:]) <= 2 / 3  # largest-blob selection keeps all of it
    same_accuracy(evaluate(results, scene), ref)


def test_a_white_dog_between_the_feet_is_cut_by_colour(clean_scene):
    """A white blob (0.32 × 0.14 body heights, as the dog-walker's dog) walking with the person: first
    behind him, touching his trailing foot, then (frames 15 to 25) moving in until its body lies between
    his feet, inside the region the last fits predict. The region cannot cut what lies inside it; the
    colour cut (leg_appearance), which learnt the dog's colour while it was behind, does: at most a third
    of the dog stays with the person from then on (without the colour cut most of it does), and the
    angles stay within 1° of the clean scene's MAE, with no leg swaps."""
    scene, ref = clean_scene
    h, dogs = scene.params.body_px, []

    def dog(frame, i):
        behind = 0.2 * h * float(np.clip((25 - i) / 10, 0, 1))
        cx = float(np.mean(scene.nodes[i, [9, 10], 0])) - behind
        m = np.zeros(frame.shape[:2], np.uint8)
        cv2.ellipse(m, (int(cx), int(scene.params.ground_y - 0.08 * h)), (int(0.16 * h), int(0.07 * h)), 0, 0,
                    360, 255, -1)
        m[scene.masks[i]] = 0  # behind the person
        frame[m > 0] = 235
        dogs.append(m > 0)

    frames = overlaid(scene, dog)

    def kept_and_accuracy(colour_cut: bool):
        params = TrackerParams(front=FrontEndParams(colour_cut=colour_cut))
        results = list(Tracker(scene.background, scene.params.fps, params, direction=1).run(frames))
        kept = [(r.front.silhouette & d).sum() / d.sum() for r, d in zip(results, dogs, strict=True)]
        return float(np.median(kept[25:])), evaluate(results, scene)

    kept, acc = kept_and_accuracy(True)
    kept_region_only = kept_and_accuracy(False)[0]
    assert kept <= 1 / 3 < kept_region_only, (kept, kept_region_only)
    same_accuracy(acc, ref)


def test_a_blob_crossing_the_legs(clean_scene):
    """A small blob moving through the knees (it merges with the person while it crosses)."""
    scene, ref = clean_scene
    h = scene.params.body_px

    def crossing(frame, i):
        cv2.circle(frame, (int(10 + 5 * i), int(scene.nodes[i, 7, 1])), int(0.04 * h), (200, 60, 200), -1)

    results = list(Tracker(scene.background, scene.params.fps).run(overlaid(scene, crossing)))
    same_accuracy(evaluate(results, scene), ref)


# ---------------------------------------------------------------- scale, working resolution

def track_folder(folder: Path) -> tuple[np.ndarray, np.ndarray, float]:
    """(nodes in input pixels, clinical angles, working scale) of the CLI's input path on a folder."""
    args = argparse.Namespace(input=folder, fps=None, odd_field=False, background=None, max_frames=None)
    source, background = stickgait.open_input(args)
    results = list(Tracker(background, source.fps, direction=1).run(f for _, f in source))
    nodes = np.stack([r.nodes for r in results]) * source.scale
    return nodes, np.stack([r.clinical[:4] for r in results]), source.working_scale


@pytest.fixture(scope="module")
def reference_1x(tmp_path_factory):
    scene = render_scene(SceneParams(n_frames=24))
    return scene, track_folder(write_scene(scene, tmp_path_factory.mktemp("x1")))


@pytest.mark.parametrize("size", [(768, 720), (720, 1280)], ids=["3x", "portrait"])
def test_the_same_motion_at_another_scale(size, reference_1x, tmp_path):
    """3× the pixels, or a portrait 720×1280 frame: frames are shrunk to a person of ~200 px, nodes come
    back in input pixels as accurate relative to the body as at 1×, and the hip/knee angles agree with
    the 1× run's within 4° mean absolute difference (each run is 3–4° from the truth)."""
    scene1, (nodes1, angles1, scale1) = reference_1x
    scene = render_scene(SceneParams(width=size[0], height=size[1], n_frames=24))
    nodes, angles, scale = track_folder(write_scene(scene, tmp_path))
    assert scale1 == 1.0 and 180 <= scene.params.body_px / scale <= 220
    rel = np.median(np.linalg.norm(nodes - scene.nodes, axis=2)) / scene.params.body_px
    rel1 = np.median(np.linalg.norm(nodes1 - scene1.nodes, axis=2)) / scene1.params.body_px
    assert rel <= max(0.03, 1.5 * rel1), (rel, rel1)
    assert np.all(np.mean(np.abs(angles[1:] - angles1[1:]), axis=0) <= 4.0)


# ---------------------------------------------------------------- camera shake

def test_camera_shake_of_two_pixels_is_tolerated(clean_scene):
    """Every frame shifted by a random whole offset of at most 2 px: each frame is moved back onto the
    background, so the silhouette matches the truth with IoU ≥ 0.95 on average (a steady camera: 0.97),
    and the angles stay within 1° MAE of the steady run's, with no leg swaps."""
    scene, ref = clean_scene
    offsets = np.random.default_rng(5).integers(-2, 3, size=(len(scene.frames), 2))

    def shift(image: np.ndarray, o: np.ndarray) -> np.ndarray:
        m = np.float32([[1, 0, o[0]], [0, 1, o[1]]])
        return cv2.warpAffine(image, m, image.shape[1::-1], borderMode=cv2.BORDER_REPLICATE)

    frames = [shift(f, o) for f, o in zip(scene.frames, offsets, strict=True)]
    results = list(Tracker(scene.background, scene.params.fps).run(frames))
    ious = [(r.front.silhouette & m).sum() / (r.front.silhouette | m).sum()
            for r, m in zip(results, scene.masks, strict=True)]
    assert np.mean(ious) >= 0.95
    # the shift is measured to 0.1 px once the person's place is known (frame 0 has no mask yet)
    assert all(np.allclose(r.front.shift, o, atol=0.1) for r, o in zip(results[1:], offsets[1:], strict=True))
    same_accuracy(evaluate(results, scene), ref)


# ---------------------------------------------------------------- entering and leaving

def test_walking_into_and_out_of_the_frame():
    """A window onto a wider overground scene: the person walks in from the left and out at the right.
    Lost while out of view, a figure on every frame with the whole body in view (mostly ok), never a
    figure outside the frame, no crash in between."""
    wide = render_scene(SceneParams(width=512, n_frames=90, mode="overground"))
    x0 = int(np.flatnonzero(wide.masks[0].any(axis=0)).max()) + 2  # the window starts just past him …
    width = int(np.flatnonzero(wide.masks[-1].any(axis=0)).min()) - 2 - x0  # … and ends before his end
    frames = [f[:, x0:x0 + width].copy() for f in wide.frames]
    masks = [m[:, x0:x0 + width] for m in wide.masks]
    results = list(Tracker(wide.background[:, x0:x0 + width].copy(), wide.params.fps).run(frames))
    assert [r.index for r in results] == list(range(len(frames)))
    full = [m.any() and not (m[:, 0].any() or m[:, -1].any()) for m in masks]
    empty = [not m.any() for m in masks]
    assert any(empty[:10]) and any(empty[-10:]) and sum(full) >= 20  # it does enter and leave
    for r, is_full, is_empty in zip(results, full, empty, strict=True):
        if is_empty:
            assert r.status == "lost"
        if is_full:
            assert r.status != "lost" and np.isfinite(r.nodes).all()
        if np.isfinite(r.nodes).all():
            assert np.all(r.nodes[:, 0] > -0.2 * wide.params.body_px)
            assert np.all(r.nodes[:, 0] < width + 0.2 * wide.params.body_px)
    ok = sum(r.status == "ok" for r, f in zip(results, full, strict=True) if f)
    assert ok >= 0.8 * sum(full)
