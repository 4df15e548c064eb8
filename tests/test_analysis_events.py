"""Gait events and parameters on the TRUE trajectories of short rendered scenes (no tracking error),
and the detector on the real marker trial the scenes' motion came from.

Three references: the embedded motion's own heel strike (gait phase 0: tracker/gait_motion.py put it
at the mocap trial's Zeni heel strike, so Zeni's maxima alone find it to a fraction of a frame: the
parabolic refinement of a peak sampled at 30 fps is good to ~0.1 frame); the scene's physical events
(heel reaches / toe leaves the rendered ground), which the detector's heel strikes (timed from the
ankle's descent, analysis/events.py) must hit while Zeni's lag them by ≈ 6.6 % of the cycle; and the
mocap trial's marker events (tools/events_accuracy.py --mocap), on which Zeni's heel strikes lag by
≈ 4.7 %. Toe off keeps Zeni's ankle-based estimate: on the mocap it is unbiased, in the scenes it comes
TO_BIAS of the cycle after the rendered toe leaves the ground (the scene's toe rises a little early).
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

pytest.importorskip("scipy")

from conftest import ROOT, shared_data  # noqa: E402

from analysis.events import ZENI_LAG, detect  # noqa: E402
from analysis.gait import AnalysisOptions, analyse_table  # noqa: E402
from analysis.lowpass import design, filtfilt_segments  # noqa: E402
from analysis.scene_truth import true_parameters, truth_table  # noqa: E402
from tracker import figure  # noqa: E402
from tracker.scene import SceneParams, pose_columns, render_scene  # noqa: E402

TO_BIAS = 0.029  # of the stride: measured by tools/events_accuracy.py, see the docstring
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


def test_zeni_maxima_are_the_motions_own_heel_strikes_to_a_tenth_of_a_frame(case):
    scene, _ = case
    p = scene.params
    zeni = detect(scene.nodes, np.arange(p.n_frames), p.fps, p.direction, descent=False)
    for leg in "ab":
        found = np.array([e.time_s for e in zeni if e.leg == leg and e.kind == "heel_strike"])
        true = motion_strikes(p, leg)
        inner = true[(true > 3 / p.fps) & (true < (p.n_frames - 4) / p.fps)]  # an extremum needs both sides
        assert len(inner) >= 1
        err = np.array([np.min(np.abs(found - t)) for t in inner]) * p.fps
        assert err.max() < 0.1, err
        assert len(found) <= len(true)  # nothing spurious


def test_events_against_the_physical_ones(case):
    """Heel strikes on the physical ones (Zeni's would be ~2-2.5 frames late here), toe offs with the
    known bias."""
    scene, ga = case
    p = scene.params
    frames = p.stride_s * p.fps
    n_true = {"heel_strike": 0, "toe_off": 0}
    for leg, kind, _, t in scene.events:
        if not 3 / p.fps < t < (p.n_frames - 4) / p.fps:
            continue
        n_true[kind] += 1
        found = [e.time_s for e in ga.events if e.leg == leg and e.kind == kind]
        err = min(((f - t) * p.fps for f in found), key=abs)
        if kind == "heel_strike":
            assert abs(err) < 0.5, (leg, kind, err)
        else:
            assert abs(err - TO_BIAS * frames) < 1.0, (leg, kind, err, TO_BIAS * frames)
    assert min(n_true.values()) >= 2
    assert sum(e.frame == round(e.time_s * p.fps) for e in ga.events) == len(ga.events)


def test_heel_strikes_through_whole_pixel_noise(case):
    """Nodes rounded to whole pixels after 0.7 px of jitter, as a tracker gives them: every heel strike
    stays within a frame of the physical one (the descent's lag is pooled over the recording's strikes
    and weighed against the mocap's), where Zeni's alone are about two frames late."""
    scene, _ = case
    p = scene.params
    nodes = np.round(scene.nodes + np.random.default_rng(0).normal(0.0, 0.7, scene.nodes.shape))
    table = pose_columns(nodes, p.direction, p.fps)
    table.update(status=np.array(["ok"] * p.n_frames), energy=np.zeros(p.n_frames))
    table = {c: table[c] for c in figure.POSE_COLUMNS}
    strikes = [(leg, t) for leg, kind, _, t in scene.events
               if kind == "heel_strike" and 3 / p.fps < t < (p.n_frames - 4) / p.fps]
    ga = analyse_table(table, {"fps": p.fps})
    opt = AnalysisOptions()
    filtered = filtfilt_segments(nodes, design(p.fps, opt.cutoff_hz, opt.filter_order))  # as analyse_table
    zeni = detect(filtered, np.arange(p.n_frames), p.fps, p.direction, descent=False)
    for events, bound in ((ga.events, 1.0), (zeni, None)):
        err = [min(((e.time_s - t) * p.fps for e in events if e.leg == leg and e.kind == "heel_strike"),
                   key=abs) for leg, t in strikes]
        if bound is None:
            assert np.median(err) > 1.5, err
        else:
            assert np.max(np.abs(err)) < bound, err


def test_without_a_readable_descent_the_mocap_lag_is_taken():
    """An ankle that swings but never descends (flat y): each heel strike is Zeni's maximum less
    ZENI_LAG of the period, Zeni's mean lag on the mocap trial."""
    fps, period, n = 30.0, 36.0, 200
    k = np.arange(n)
    nodes = np.zeros((n, 11, 2))
    nodes[:, 9, 0] = 50 * np.cos(2 * np.pi * k / period)  # leg a's maxima at multiples of the period
    nodes[:, 10, 0] = -nodes[:, 9, 0]
    zeni = [e.time_s for e in detect(nodes, k, fps, 1, descent=False) if e.kind == "heel_strike"]
    found = [e.time_s for e in detect(nodes, k, fps, 1) if e.kind == "heel_strike"]
    assert len(found) == len(zeni) >= 8
    assert np.allclose(np.array(zeni) - found, ZENI_LAG * period / fps, atol=0.02 / fps)


def zeni_signal(phase: np.ndarray, amp: float = 10.0, stance: float = 0.6) -> np.ndarray:
    """A Zeni signal (ankle − hip along the walk) of the given gait phase: highest at heel strike (phase
    0), falling through stance to its lowest at toe off, rising again through swing."""
    p = np.mod(phase, 1.0)
    return np.where(p < stance, amp * np.cos(np.pi * p / stance),
                    -amp * np.cos(np.pi * (p - stance) / (1 - stance)))


def strikes_of(sa: np.ndarray, sb: np.ndarray, fps: float = 25.0) -> list[tuple[str, int]]:
    nodes = np.zeros((len(sa), 11, 2))
    nodes[:, 9, 0], nodes[:, 10, 0] = sa, sb
    return [(e.leg, e.frame) for e in detect(nodes, np.arange(len(sa)), fps, 1, descent=False)
            if e.kind == "heel_strike"]


def test_a_heel_strike_out_of_the_cycle_order_is_dropped():
    """A start whose first fits put leg a on the other limb: its ankle swings out and back over the first
    frames, a maximum 3 frames before leg b's heel strike, with no toe off of leg b between. That strike
    goes (a step of an eighth of a stride is not walking); every true strike stays."""
    t = np.arange(60.0)
    sa, sb = zeni_signal((t - 18) / 24), zeni_signal((t - 6) / 24)
    sa[:9] = np.array([-1.0, -0.3, 0.4, 1.0, 0.5, 0.2, -0.2, -0.6, -0.9]) * 10
    assert strikes_of(sa, sb) == [("b", 6), ("a", 18), ("b", 30), ("a", 42), ("b", 54)]


def test_asymmetric_steps_keep_every_heel_strike():
    """A markedly asymmetric gait (leg b strikes 30 % of the stride after leg a, not 50 %): every strike of
    both legs is kept."""
    t = np.arange(90.0)
    found = strikes_of(zeni_signal((t - 5) / 30), zeni_signal((t - 14) / 30))
    assert found == [("a", 5), ("b", 14), ("a", 35), ("b", 44), ("a", 65), ("b", 74)]


def test_heel_strikes_on_the_real_marker_trial():
    """On the mocap trial resampled to 30 fps (hip and ankle joint centres only, as a video gives them),
    the heel strikes fall within half a frame of the heel's contact read from the foot markers (a third
    in the median: each strike keeps its own Zeni lag's spread, 35-53 ms here, around the recording's
    median), and Zeni's alone lag every one by more than a frame (CONTACT_AFTER_DESCENT was measured on
    this trial: the scenes above are the independent check)."""
    path = shared_data("gait_mocap") / "gait-pig_sagittal.csv"
    spec = importlib.util.spec_from_file_location("events_accuracy", ROOT / "tools" / "events_accuracy.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    t, c = tool.load_mocap(path)
    _, _, truth = tool.mocap_truth(t, c)
    refined, _, _ = tool.mocap_errors(t, c, truth, 30.0, descent=True)
    zeni, _, _ = tool.mocap_errors(t, c, truth, 30.0, descent=False)
    assert len(refined["heel_strike"]) == len(zeni["heel_strike"]) >= 4
    assert np.max(np.abs(refined["heel_strike"])) < 1 / 60
    assert np.median(np.abs(refined["heel_strike"])) < 1 / 90
    assert np.min(zeni["heel_strike"]) > 1 / 30
    assert np.max(np.abs(refined["toe_off"])) < 1 / 30


def test_parameters_match_the_scene(case):
    scene, ga = case
    truth = true_parameters(scene)
    assert ga.parameter("cadence").value == pytest.approx(truth["cadence"], rel=0.005)
    assert ga.parameter("stride_time").value == pytest.approx(truth["stride_time"], rel=0.005)
    assert ga.parameter("step_time").value == pytest.approx(truth["stride_time"] / 2, rel=0.005)
    # stance = toe off − heel strike: toe offs carry their bias, heel strikes none
    assert ga.parameter("stance_pct").value == pytest.approx(truth["stance_pct"] + 100 * TO_BIAS, abs=1.5)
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
