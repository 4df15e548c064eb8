"""Gait events and parameters on the TRUE trajectories of short rendered scenes (no tracking error).

Two references: the embedded motion's own heel strike (gait phase 0: tracker/gait_motion.py put it at
the mocap trial's Zeni heel strike, so our detector should find it to a fraction of a frame: the
parabolic refinement of a peak sampled at 30 fps is good to ~0.1 frame), and the scene's physical
events (heel reaches / toe leaves the rendered ground). Against the physical ones the ankle-based
Zeni events are systematically late by a constant share of the cycle in these scenes (heel strike
≈ 6.4 %, toe off ≈ 2.9 %: the rendered heel lands when the swing dorsiflexion bump ends, before the
ankle's most anterior point), so those checks use that bias plus one frame.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("scipy")

from analysis.gait import AnalysisOptions, analyse_table  # noqa: E402
from analysis.scene_truth import true_parameters, truth_table  # noqa: E402
from tracker.scene import SceneParams, render_scene  # noqa: E402

HS_BIAS, TO_BIAS = 0.064, 0.029  # of the stride: measured by tools/events_accuracy.py, see the docstring
VARIANTS = [("treadmill", 1, 100.0), ("treadmill", -1, 120.0), ("overground", 1, 120.0),
            ("overground", -1, 100.0)]


@pytest.fixture(scope="module", params=VARIANTS, ids=lambda v: f"{v[0]}{v[1]:+d}-{v[2]:g}")
def case(request):
    mode, d, cadence = request.param
    params = SceneParams(width=384 if mode == "overground" else 256, n_frames=90, mode=mode, direction=d,
                         cadence=cadence, start_phase=0.3)
    scene = render_scene(params)
    return scene, analyse_table(truth_table(scene), {"fps": params.fps})


def motion_strikes(p: SceneParams, leg: str) -> np.ndarray:
    """Times (s) where the leg's gait phase is 0 (leg b runs half a cycle behind leg a)."""
    offset = 0.0 if leg == "a" else 0.5
    k = np.arange(-2, p.n_frames / (p.fps * p.stride_s) + 2)
    t = (k + offset - p.start_phase) * p.stride_s
    return t[(t >= 0) & (t <= (p.n_frames - 1) / p.fps)]


def test_direction_comes_from_the_figure(case):
    scene, ga = case
    assert ga.direction == scene.params.direction
    assert not [m for m in ga.messages if "direction" in m]


def test_heel_strikes_are_the_motions_own_to_a_tenth_of_a_frame(case):
    scene, ga = case
    p = scene.params
    for leg in "ab":
        found = np.array([e.time_s for e in ga.events if e.leg == leg and e.kind == "heel_strike"])
        true = motion_strikes(p, leg)
        inner = true[(true > 3 / p.fps) & (true < (p.n_frames - 4) / p.fps)]  # an extremum needs both sides
        assert len(inner) >= 1
        err = np.array([np.min(np.abs(found - t)) for t in inner]) * p.fps
        assert err.max() < 0.1, err
        assert len(found) <= len(true)  # nothing spurious


def test_events_against_the_physical_ones_carry_only_the_known_bias(case):
    scene, ga = case
    p = scene.params
    frames = p.stride_s * p.fps
    n_true = 0
    for leg, kind, _, t in scene.events:
        if not 3 / p.fps < t < (p.n_frames - 4) / p.fps:
            continue
        n_true += 1
        found = [e.time_s for e in ga.events if e.leg == leg and e.kind == kind]
        bias = (HS_BIAS if kind == "heel_strike" else TO_BIAS) * frames
        err = min(((f - t) * p.fps for f in found), key=lambda x: abs(x - bias))
        assert abs(err - bias) < 1.0, (leg, kind, err, bias)
    assert n_true >= 4


def test_parameters_match_the_scene(case):
    scene, ga = case
    truth = true_parameters(scene)
    assert ga.parameter("cadence").value == pytest.approx(truth["cadence"], rel=0.005)
    assert ga.parameter("stride_time").value == pytest.approx(truth["stride_time"], rel=0.005)
    assert ga.parameter("step_time").value == pytest.approx(truth["stride_time"] / 2, rel=0.005)
    # stance = toe off − heel strike: the two biases above differ by 3.5 % of the cycle
    assert ga.parameter("stance_pct").value == pytest.approx(truth["stance_pct"] - 100 * (HS_BIAS - TO_BIAS),
                                                             abs=1.5)
    assert ga.parameter("swing_pct").value == pytest.approx(100 - ga.parameter("stance_pct").value)
    # the legs move alike (leg b half a cycle later): no asymmetry beyond sampling
    assert ga.parameter("step_time_asymmetry").value < 1.0
    assert ga.parameter("stance_asymmetry").value < 1.0
    assert ga.parameter("running").value == 0.0
    # stride length: the scene's treadmill belt runs at the overground walk's varying speed, and the
    # ground speed is read in mid-stance, where it is ~5 % below the stride's mean; overground ~1.5 %
    tol = 0.07 if scene.params.mode == "treadmill" else 0.03
    assert ga.parameter("stride_length_px").value == pytest.approx(truth["stride_length_px"], rel=tol)
    assert ga.parameter("stride_length_px").n == ga.quality["cycles_used"] >= 2


def test_range_of_motion_is_the_truths(case):
    scene, ga = case
    # ROM of the true knee angle over a stride: the cycle curves are resampled, so within a degree
    knee = scene.truth["knee_flex_a"]
    assert ga.parameter("rom_knee_flex_a").value == pytest.approx(np.ptp(knee), abs=1.5)
    cyc = ga.cycles["a"]
    assert cyc.curves["knee_flex_a"].shape == (cyc.n_used, 101)
    assert 55 < cyc.toe_off_pct < 70


def test_metres_from_the_subjects_height_use_the_tracked_body_height(case):
    scene, _ = case
    ga = analyse_table(truth_table(scene), {"fps": 30.0}, options=AnalysisOptions(subject_height_m=1.75))
    px_per_m = scene.params.body_px / 1.75  # the scene's sticks are the body model's fractions of its height
    assert ga.parameter("stride_length_m").value == pytest.approx(
        ga.parameter("stride_length_px").value / px_per_m, rel=1e-6)
    assert ga.parameter("speed_m_s").value == pytest.approx(ga.parameter("speed_px_s").value / px_per_m,
                                                            rel=1e-6)
    fixed = analyse_table(truth_table(scene), {"fps": 30.0}, options=AnalysisOptions(px_per_m=100.0))
    assert fixed.parameter("stride_length_m").value == pytest.approx(
        fixed.parameter("stride_length_px").value / 100.0)
