"""Parameters from hand-made event sequences with known answers, the normal reference and the scores."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("scipy")

from analysis import normal  # noqa: E402
from analysis.cycles import find_cycles, normalise  # noqa: E402
from analysis.events import Event, dominant_period  # noqa: E402
from analysis.options import BANDS  # noqa: E402
from analysis.parameters import compute, symmetry_index  # noqa: E402
from analysis.scores import gvs, scores  # noqa: E402

FPS = 100.0


def pattern(stance: float, n_strides: int = 4, stride: float = 1.0, shift_b: float = 0.5) -> list[Event]:
    """Events of two legs with a given stance fraction; leg b starts shift_b strides after leg a."""
    ev = []
    for leg, offset in (("a", 0.1), ("b", 0.1 + shift_b * stride)):
        for k in range(n_strides + 1):
            t = offset + k * stride
            ev.append(Event(leg, "heel_strike", int(round(t * FPS)), t))
            ev.append(Event(leg, "toe_off", int(round((t + stance * stride) * FPS)), t + stance * stride))
    return sorted(ev, key=lambda e: e.time_s)


def run(events: list[Event], n: int = 700):
    valid = np.ones(n, bool)
    used = {leg: find_cycles(events, leg, valid, 0)[0] for leg in "ab"}
    legs = {leg: normalise(used[leg], {}, np.arange(n) / FPS, 0) for leg in "ab"}
    nodes = np.zeros((n, 11, 2))
    params = compute(used, legs, events, nodes, np.arange(n) / FPS, valid, 0, 1, None)
    return {p.name: p for p in params}


def test_walking_pattern_known_answers():
    p = run(pattern(0.6))
    assert p["cadence"].value == pytest.approx(120.0)  # steps of 0.5 s
    assert p["stride_time"].value == pytest.approx(1.0)
    assert p["stance_pct"].value == pytest.approx(60.0)
    assert p["swing_pct"].value == pytest.approx(40.0)
    assert p["double_support_pct"].value == pytest.approx(20.0)  # 2 × (0.6 − 0.5)
    assert p["duty_factor"].value == pytest.approx(0.6) and p["running"].value == 0.0
    assert p["step_time_asymmetry"].value == pytest.approx(0.0, abs=1e-9)
    assert p["stride_time"].n == 8 and p["step_time"].n == 9


def test_running_pattern_has_no_double_support():
    p = run(pattern(0.4))
    assert p["double_support_pct"].value == pytest.approx(0.0)
    assert p["running"].value == 1.0


def test_asymmetric_steps_give_the_symmetry_index():
    p = run(pattern(0.6, shift_b=0.4))  # steps a→b 0.4 s, b→a 0.6 s
    assert p["step_time_asymmetry"].value == pytest.approx(symmetry_index(0.6, 0.4))
    assert symmetry_index(0.6, 0.4) == pytest.approx(40.0)
    assert p["cadence"].value == pytest.approx(120.0)


def test_a_missed_heel_strike_excludes_the_long_cycle():
    ev = [e for e in pattern(0.6) if not (e.leg == "a" and e.kind == "heel_strike" and 2.0 < e.time_s < 2.2)]
    ev = [e for e in ev if not (e.leg == "a" and e.kind == "toe_off" and 1.6 < e.time_s < 1.8)]
    cycles, excluded = find_cycles(ev, "a", np.ones(700, bool), 0)
    # the 2 s pair without a strike is excluded, and so is the partial cycle after the last strike
    assert len(cycles) == 2 and excluded == 2
    assert [c.t0 for c in cycles] == pytest.approx([0.1, 3.1])


def test_dominant_period_of_a_sampled_gait_like_signal():
    t = np.arange(200) / 30.0
    s = np.sin(2 * np.pi * t / 1.1) + 0.3 * np.sin(4 * np.pi * t / 1.1 + 1)
    assert dominant_period(s) == pytest.approx(1.1 * 30, rel=0.01)


def test_normal_table_signs_points_and_bands():
    for band in BANDS:
        c = normal.curves(band)
        assert set(c) == {"hip_flex", "knee_flex", "trunk_tilt"}
        mean, sd = c["knee_flex"]
        assert mean.shape == sd.shape == (101,)
        table_mean = normal.table()[band]["Knee Flex/Extension"][0]
        np.testing.assert_allclose(mean[::2], table_mean)  # the 2 % points are the table's
        assert 40 < mean.max() < 70 and 55 <= int(np.argmax(mean)) <= 80  # knee flexion +, peak in swing
        assert c["hip_flex"][0][0] > 20 > c["hip_flex"][0][50]  # hip flexed at heel strike, extended late
    ex = [normal.band_excursion(b) for b in BANDS]
    assert all(x < y for x, y in zip(ex[:-1], ex[1:], strict=True))  # grows with speed
    assert [normal.choose_band(x) for x in ex] == list(BANDS)
    assert normal.choose_band(float("nan")) is None


def test_gvs_and_gps():
    c = normal.curves("Free")
    assert gvs(c["knee_flex"][0], c["knee_flex"][0]) == 0.0
    assert gvs(c["knee_flex"][0] + 5.0, c["knee_flex"][0]) == pytest.approx(5.0)
    legs = {}
    for leg, offset in (("a", 3.0), ("b", 4.0)):
        lc = normalise([], {}, np.zeros(1), 0)
        lc.mean = {f"hip_flex_{leg}": c["hip_flex"][0] + offset, f"knee_flex_{leg}": c["knee_flex"][0]}
        legs[leg] = lc
    s = scores(legs, c)
    assert s["GVS hip_flex_a"] == pytest.approx(3.0) and s["GVS knee_flex_b"] == pytest.approx(0.0)
    assert s["GPS"] == pytest.approx(np.sqrt((9 + 16) / 4))


def test_the_normal_hip_is_moved_onto_our_hip_angle():
    """Our hip angle is the thigh against the hip→neck line, the table's against the pelvis: a walker whose
    thigh swings from the vertical exactly as the table's (its hip flexion − pelvic tilt) and whose trunk
    leans 5° forward scores a hip GVS of 0 against the moved reference, and of about the pelvic tilt
    against the table's own hip."""
    t = normal.table()["Free"]
    pct51 = np.linspace(0.0, 100.0, 51)
    thigh = np.interp(normal.PCT, pct51, t["Hip Flex/Extension"][0] - t[normal.PELVIS][0])
    ours = thigh + 5.0  # hip flexion = thigh from the vertical + the trunk's forward tilt
    moved, plain = normal.curves("Free", 5.0), normal.curves("Free")
    assert gvs(ours, moved["hip_flex"][0]) == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_array_equal(moved["hip_flex"][1], plain["hip_flex"][1])  # the SD is the table's
    np.testing.assert_array_equal(moved["knee_flex"][0], plain["knee_flex"][0])
    tilt = np.interp(normal.PCT, pct51, t[normal.PELVIS][0])
    assert gvs(ours, plain["hip_flex"][0]) == pytest.approx(np.sqrt(np.mean((tilt - 5.0) ** 2)))


def test_a_rendered_walk_is_scored_against_the_moved_hip():
    """The analysis moves the hip reference by the walker's own mean trunk tilt (a message says so): on
    the rendered mocap walk the hip's mean offset from it is the walker's own few degrees, not ~12°."""
    from analysis.gait import analyse_table, walker_trunk_tilt
    from analysis.scene_truth import truth_table
    from tracker.scene import SceneParams, render_scene

    ga = analyse_table(truth_table(render_scene(SceneParams(n_frames=120))), {"fps": 30.0})
    trunk = walker_trunk_tilt(ga.cycles)
    assert 0.0 < trunk < 10.0  # the rendered walker leans a few degrees forward
    moved = normal.curves(ga.normal_band, trunk)["hip_flex"][0]
    np.testing.assert_array_equal(ga.normal["hip_flex"][0], moved)
    assert any(m.startswith("normal hip flexion:") for m in ga.messages)
    offset = float(np.mean(ga.cycles["a"].mean["hip_flex_a"] - ga.normal["hip_flex"][0]))
    plain = float(np.mean(ga.cycles["a"].mean["hip_flex_a"] - normal.curves(ga.normal_band)["hip_flex"][0]))
    assert abs(offset) < 6.0 < abs(plain), (offset, plain)


def test_bad_options_are_input_errors_and_a_named_band_is_used():
    from analysis.gait import AnalysisOptions, analyse_table
    from tracker.errors import InputError

    for bad in ({"normal_band": "Medium"}, {"direction": 2}, {"subject_height_m": -1.7}, {"cutoff_hz": 0}):
        with pytest.raises(InputError):
            AnalysisOptions(**bad)
    from analysis.scene_truth import truth_table
    from tracker.scene import SceneParams, render_scene

    table = truth_table(render_scene(SceneParams(n_frames=60)))
    ga = analyse_table(table, {"fps": 30.0}, options=AnalysisOptions(normal_band="VerySlow"))
    assert ga.normal_band == "VerySlow"
    np.testing.assert_array_equal(ga.normal["knee_flex"][0], normal.curves("VerySlow")["knee_flex"][0])
    ga = analyse_table(table, {"fps": 30.0}, options=AnalysisOptions(cutoff_hz=20.0))
    assert any(m.startswith("low-pass skipped") for m in ga.messages)
