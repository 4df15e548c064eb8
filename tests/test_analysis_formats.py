"""The same analysis from the .mcap, .rrd and .poses.csv of one tracked run; bad or short input."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("scipy")
pytest.importorskip("mcap")

from analysis.gait import AnalysisOptions, analyse, analyse_table  # noqa: E402
from analysis.scene_truth import truth_table  # noqa: E402
from recorders.base import FanOut  # noqa: E402
from recorders.mcap_sink import McapRecorder  # noqa: E402
from recorders.poses_recorder import PosesRecorder  # noqa: E402
from recorders.rerun_sink import RerunRecorder  # noqa: E402
from tracker.errors import InputError  # noqa: E402
from tracker.evaluation import track_scene  # noqa: E402
from tracker.scene import SceneParams, render_scene  # noqa: E402

N_FRAMES = 48  # 125 steps/min: 1.7 strides, one complete cycle per leg at least


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    scene = render_scene(SceneParams(n_frames=N_FRAMES, cadence=125.0, start_phase=0.1))
    results = track_scene(scene)
    out = tmp_path_factory.mktemp("rec") / "run"
    meta = {"input": "rendered scene", "frame_size": [256, 240], "fps": 30.0, "stickgait_version": "test"}
    with FanOut(McapRecorder(out.with_suffix(".mcap")), RerunRecorder(out.with_suffix(".rrd")),
                PosesRecorder(out.with_suffix(".poses.csv"))) as rec:
        rec.begin(meta)
        for r, f in zip(results, scene.frames, strict=True):
            rec.write(r, f)
    return scene, {fmt: out.parent / f"run.{fmt}" for fmt in ("mcap", "rrd", "poses.csv")}


def comparable(ga) -> dict:
    d = ga.to_dict()
    del d["source"], d["meta"]
    return d


def test_mcap_rrd_and_csv_give_identical_analyses(recordings):
    scene, paths = recordings
    results = {fmt: analyse(p, AnalysisOptions(subject_height_m=1.75)) for fmt, p in paths.items()}
    ref = comparable(results["mcap"])
    assert ref["quality"]["cycles_used"] >= 1, results["mcap"].messages
    assert ref["fps"] == 30.0 and ref["direction"] == 1
    for fmt in ("rrd", "poses.csv"):
        assert comparable(results[fmt]) == ref, fmt
    text = json.dumps(results["poses.csv"].to_dict(), allow_nan=False)  # NaN became null
    assert "NaN" not in text
    assert results["mcap"].source == str(paths["mcap"])
    assert results["mcap"].parameter("stride_length_m").value > 0


def test_no_complete_cycle_gives_a_message_not_an_error(recordings):
    scene, _ = recordings
    table = truth_table(scene)
    short = {k: v[:20] for k, v in table.items()}  # 0.67 s: less than a stride
    ga = analyse_table(short, {"fps": 30.0}, "short")
    assert ga.cycles["a"].n_used == ga.cycles["b"].n_used == 0
    assert any(m.startswith("no complete gait cycle") for m in ga.messages)
    assert np.isnan(ga.parameter("cadence").value) or ga.parameter("cadence").n > 0
    assert np.isnan(ga.parameter("stride_time").value) and ga.parameter("stride_time").n == 0
    assert "GPS" not in ga.scores
    json.dumps(ga.to_dict(), allow_nan=False)


def test_all_lost_and_empty_recordings_analyse_to_messages(recordings):
    scene, _ = recordings
    table = truth_table(scene)
    lost = dict(table, status=np.array(["lost"] * N_FRAMES))
    for k in table:
        if k not in ("frame", "time_s", "status"):
            lost[k] = np.full(N_FRAMES, np.nan)
    ga = analyse_table(lost, {}, "lost")  # no fps in the metadata: estimated from time_s
    assert ga.fps == 30.0 and ga.quality["lost"] == N_FRAMES and not ga.events
    assert any("no complete gait cycle" in m for m in ga.messages)
    empty = {k: v[:0] for k, v in table.items()}
    ga = analyse_table(empty, {}, "empty")
    assert ga.quality["frames"] == 0 and any("no complete gait cycle" in m for m in ga.messages)


def test_bad_files_are_one_line_input_errors(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap" * 10)
    for path in (junk, tmp_path / "missing.poses.csv", tmp_path / "notes.txt"):
        with pytest.raises(InputError) as err:
            analyse(path)
        assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_gaps_short_ones_bridged_long_ones_split_and_counted(recordings):
    scene = render_scene(SceneParams(n_frames=150, cadence=110.0))
    table = truth_table(scene)
    full = analyse_table(table, {"fps": 30.0})
    short = dict(table, status=table["status"].astype("<U16"))
    short["status"][60:63] = "low_confidence"  # 0.1 s: interpolated
    ga = analyse_table(short, {"fps": 30.0})
    assert ga.quality["gaps_filled"] == 3 and ga.quality["low_confidence"] == 3
    assert ga.quality["cycles_used"] == full.quality["cycles_used"]
    assert ga.parameter("cadence").value == pytest.approx(full.parameter("cadence").value, rel=1e-3)
    long = dict(table, status=table["status"].astype("<U16"))
    long["status"][60:75] = "lost"  # 0.5 s: splits the data
    ga = analyse_table(long, {"fps": 30.0})
    assert ga.quality["gaps_filled"] == 0
    assert np.isnan(ga.angles["knee_flex_a"][60:75]).all()
    assert ga.quality["cycles_used"] < full.quality["cycles_used"]
    for leg in "ab":  # no used cycle spans the gap
        strikes = [e.frame for e in ga.events if e.leg == leg and e.kind == "heel_strike"]
        for start in ga.cycles[leg].starts:
            end = next(f for f in strikes if f > start)
            assert end < 60 or start >= 75, (leg, start, end)
    assert ga.quality["cycles_excluded"] > full.quality["cycles_excluded"]
