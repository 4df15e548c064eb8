"""Leg labels the tracker swapped where the legs meet are exchanged back; correct labels are kept."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("scipy")

from analysis.cycles import swing_peak_and_hip_range  # noqa: E402
from analysis.events import leg_signal  # noqa: E402
from analysis.gait import analyse_table  # noqa: E402
from analysis.scene_truth import truth_table  # noqa: E402
from tracker.scene import SceneParams, render_scene  # noqa: E402

LEG_COLUMNS = [("x7", "x8"), ("y7", "y8"), ("x9", "x10"), ("y9", "y10"), ("alpha6", "alpha7"),
               ("alpha8", "alpha9"), ("hip_flex_a", "hip_flex_b"), ("knee_flex_a", "knee_flex_b")]


@pytest.fixture(scope="module",
                params=[(1, "treadmill", 30.0), (-1, "overground", 30.0), (1, "treadmill", 25.0)])
def scene(request):
    d, mode, fps = request.param
    return render_scene(SceneParams(width=384, n_frames=int(4 * fps), direction=d, mode=mode, cadence=110.0,
                                    fps=fps))


def swapped_after(table: dict, k: int) -> dict:
    """The table with legs a and b exchanged from row k on, as a tracker's swap does."""
    out = {c: v.copy() for c, v in table.items()}
    for a, b in LEG_COLUMNS:
        out[a][k:], out[b][k:] = table[b][k:], table[a][k:]
    return out


def test_true_legs_are_never_relabelled(scene):
    ga = analyse_table(truth_table(scene), {"fps": scene.params.fps})
    assert not [m for m in ga.messages if "leg labels" in m]


def first_meeting(scene) -> int:
    """The first frame after the first second where the legs are nearest (relative to the hip)."""
    d = scene.params.direction
    gap = np.abs(leg_signal(scene.nodes, "a", d) - leg_signal(scene.nodes, "b", d))
    start = int(scene.params.fps)
    return [i for i in range(start, 2 * start) if gap[i] <= gap[i - 1] and gap[i] <= gap[i + 1]][0]


def test_a_swap_where_the_legs_meet_is_undone(scene):
    table = truth_table(scene)
    meet = first_meeting(scene)
    ref = analyse_table(table, {"fps": scene.params.fps})
    ga = analyse_table(swapped_after(table, meet + 1), {"fps": scene.params.fps})
    assert [m for m in ga.messages if "leg labels exchanged" in m] == [
        f"leg labels exchanged where the tracker swapped the legs: from frame {meet + 1} "
        "(the recording's legs a/b are relabelled)"]
    assert [(e.leg, e.kind, e.frame) for e in ga.events] == [(e.leg, e.kind, e.frame) for e in ref.events]
    np.testing.assert_allclose(ga.nodes, ref.nodes, atol=1e-4)
    np.testing.assert_allclose(ga.raw_angles["knee_flex_a"], ref.raw_angles["knee_flex_a"], atol=1e-4)
    assert ga.parameter("cadence").value == pytest.approx(ref.parameter("cadence").value, rel=1e-6)


def test_a_swap_with_a_stalled_leg_is_undone_at_25_fps():
    """At 25 fps a fitted stance leg can stand still for a frame as the legs meet (1 px quantised fits, as
    on the dog-walker clip): the bounce must still be seen, so velocities span at least two frames."""
    scene = render_scene(SceneParams(width=384, n_frames=100, cadence=110.0, fps=25.0))
    table = truth_table(scene)
    meet = first_meeting(scene)
    swapped = swapped_after(table, meet + 1)
    d = scene.params.direction
    back = 0 if np.diff(leg_signal(scene.nodes, "a", d)[meet - 1:meet + 1])[0] < 0 else 1
    for pair in LEG_COLUMNS:  # the leg moving backward (stance) holds its last position at the meeting
        swapped[pair[back]][meet] = swapped[pair[back]][meet - 1]
    ga = analyse_table(swapped, {"fps": 25.0})
    assert [m for m in ga.messages if "leg labels exchanged" in m] == [
        f"leg labels exchanged where the tracker swapped the legs: from frame {meet + 1} "
        "(the recording's legs a/b are relabelled)"]
    ref = analyse_table(table, {"fps": 25.0})
    assert ga.parameter("cadence").value == pytest.approx(ref.parameter("cadence").value, rel=0.02)


def test_a_normal_walk_has_plausible_curves(scene):
    """The rendered walk moves as the mocap trial's normal walker did: each leg's mean cycle has its knee
    flexion peak in swing within 45–75° and a hip range within 30–55° (issue #6's plausibility figures)."""
    ga = analyse_table(truth_table(scene), {"fps": scene.params.fps})
    for leg in "ab":
        peak, hip = swing_peak_and_hip_range(ga.cycles[leg], leg)
        assert 45 <= peak <= 75 and 30 <= hip <= 55, (leg, peak, hip)
