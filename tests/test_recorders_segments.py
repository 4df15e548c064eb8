"""A long .rrd as segment files of one recording: written, read back whole from any file, served, merged."""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, run_cli

from recorders.readers import read_field, read_fields, read_recording, recording_files
from recorders.rerun_cycles import CycleSeries, merge_cycle_series, read_cycle_series
from recorders.rerun_sink import RerunRecorder
from recorders.rrd_reader import open_store, segment_table, static_formats
from recorders.rrd_segments import recording_id, segment_paths
from tracker.errors import InputError
from tracker.evaluation import track_scene
from tracker.scene import SceneParams, render_scene

N_FRAMES, SEGMENT = 16, 5  # frames of the run, frames a segment holds
FPS = 30.0
RERUN = Path(shutil.which("rerun") or Path(sys.executable).with_name("rerun"))


def minutes(frames: int) -> float:
    return frames / FPS / 60


def write_run(results, frames, path: Path, segment_frames: int | None, n: int | None = None) -> Path:
    """The first n results into `path` (.rrd), segments of `segment_frames` frames (None: one file)."""
    seg = minutes(segment_frames) if segment_frames else None
    with RerunRecorder(path, segment_minutes=seg) as rec:
        rec.begin({"input": "rendered scene", "fps": FPS, "frame_size": [256, 240]})
        for r, f in list(zip(results, frames, strict=True))[:n]:
            rec.write(r, f)
    assert rec.paths == recording_files(path)
    return path


def verify(path: Path) -> None:
    if not RERUN.exists():
        pytest.skip("the rerun CLI is not installed")
    done = subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, f"{path}: {done.stdout}{done.stderr}"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The scene, its results, and the same run as one .rrd and as segments of SEGMENT frames (default
    flushes: the doubling schedule, cut at every segment's end)."""
    scene = render_scene(SceneParams(n_frames=N_FRAMES))
    results = track_scene(scene)
    out = tmp_path_factory.mktemp("segments")
    one = write_run(results, scene.frames, out / "one.rrd", None)
    seg = write_run(results, scene.frames, out / "seg.rrd", SEGMENT)
    return scene, results, one, seg


def test_a_long_run_is_segment_files_of_one_recording(runs):
    _, _, one, seg = runs
    files = recording_files(seg)
    assert [p.name for p in files] == ["seg.rrd", "seg.part002.rrd", "seg.part003.rrd", "seg.part004.rrd"]
    assert recording_files(one) == [one]
    ids = {recording_id(p) for p in files}
    assert len(ids) == 1 and None not in ids
    from rerun.chunk import RrdReader
    for p in files:
        verify(p)
        assert RrdReader(p).blueprints(), p  # the layout is in every file


def test_every_segment_holds_its_frames_and_the_static_rows(runs):
    """Each file alone is a readable stickgait recording: its frames, the metadata, image formats, colour
    maps and annotation context (logged static again at its start)."""
    _, _, one, seg = runs
    single = open_store(one)
    for k, p in enumerate(recording_files(seg)):
        table, meta, problem = segment_table(p)
        first = k * SEGMENT
        assert problem is None and meta["input"] == "rendered scene"
        np.testing.assert_array_equal(table["frame"], np.arange(first, min(first + SEGMENT, N_FRAMES)))
        store = open_store(p)
        assert static_formats(store, "/fields/sigma") == static_formats(single, "/fields/sigma")
        assert static_rows(store) == static_rows(single)


def static_rows(store) -> dict:
    """(entity, component) → the static value (the recording's properties left out: the first file's)."""
    out = {}
    for ch in store.stream().filter(content=["/**", "-/__properties/**"], is_static=True):
        batch = ch.to_record_batch()
        for name in batch.column_names:
            if ":" in name:
                out[(ch.entity_path, name)] = batch.column(name).to_pylist()[-1]
    return out


def temporal_rows(paths: list[Path]) -> dict:
    """(entity, component, frame) → the values of its rows (the log has two at frame 0) over every temporal
    row of the files, pooled as the viewer pools the files of one recording id."""
    out = {}
    for p in paths:
        for ch in open_store(p).stream().filter(content="/**", is_static=False):
            batch = ch.to_record_batch()
            if "frame" not in batch.column_names:  # the gait-cycle curves, on their own timeline
                continue
            frames = batch.column("frame").to_pylist()
            for name in ("video_time", *(n for n in batch.column_names if ":" in n)):
                values = batch.column(name)
                values = values.cast("int64") if name == "video_time" else values
                for f, v in zip(frames, values.to_pylist(), strict=True):
                    out.setdefault((ch.entity_path, name, f), []).append(repr(v))  # NaN equals NaN
    return out


def test_segments_pooled_are_the_one_file_run(runs):
    """What the viewer shows of all segments (their rows pooled by recording id) is row for row what one
    file of the same run holds, every entity, component and frame (none twice)."""
    _, _, one, seg = runs
    pooled, single = temporal_rows(recording_files(seg)), temporal_rows([one])
    assert pooled.keys() == single.keys()
    assert pooled == single


@pytest.mark.parametrize("given", ("seg.rrd", "seg.part003.rrd", "seg.part004.rrd"))
def test_any_segment_reads_back_the_whole_run(runs, given):
    _, results, one, seg = runs
    table, meta = read_recording(seg.with_name(given))
    want, _ = read_recording(one)
    assert set(table) == set(want)
    for c in want:
        np.testing.assert_array_equal(table[c], want[c], err_msg=c)
    np.testing.assert_array_equal(table["frame"], [r.index for r in results])
    assert meta["complete"] and meta["frames_read"] == N_FRAMES and meta["input"] == "rendered scene"
    assert [(s["file"], s["frames"], s["first_frame"], s["complete"]) for s in meta["segments"]] == [
        ("seg.rrd", 5, 0, True), ("seg.part002.rrd", 5, 5, True), ("seg.part003.rrd", 5, 10, True),
        ("seg.part004.rrd", 1, 15, True)]


def test_fields_come_from_the_segment_holding_them(runs):
    _, _, one, seg = runs
    wanted = [0, 4, 5, 9, 12, 15]
    for name in ("sigma", "frame", "/dp/hip"):
        got, want = read_fields(seg, name, wanted), read_fields(one, name, wanted)
        assert list(got) == wanted
        for k in wanted:
            np.testing.assert_array_equal(got[k], want[k], err_msg=f"{name} {k}")
    np.testing.assert_array_equal(read_field(seg.with_name("seg.part002.rrd"), "silhouette", 13),
                                  read_field(one, "silhouette", 13))
    with pytest.raises(InputError, match="no /fields/sigma at frame 99"):
        read_field(seg, "sigma", 99)


@pytest.mark.parametrize(("n", "files"), [(SEGMENT, 1), (SEGMENT + 1, 2), (2 * SEGMENT, 2)])
def test_a_run_that_fits_in_a_segment_is_one_file(runs, tmp_path, n, files):
    scene, results, _, _ = runs
    path = write_run(results, scene.frames, tmp_path / "short.rrd", SEGMENT, n=n)
    assert len(recording_files(path)) == files
    table, _ = read_recording(path)
    np.testing.assert_array_equal(table["frame"], np.arange(n))


def test_parts_of_an_earlier_run_are_removed_or_ignored(runs, tmp_path):
    """A new run of the same name removes the earlier run's parts; a part of another recording, or one beyond
    a gap in the numbers, is not read as the run's (and named in a one-line error when given)."""
    scene, results, _, seg = runs
    path = write_run(results, scene.frames, tmp_path / "seg.rrd", SEGMENT)
    assert len(recording_files(path)) == 4
    write_run(results, scene.frames, path, SEGMENT, n=7)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["seg.part002.rrd", "seg.rrd"]
    shutil.copy(seg.with_name("seg.part003.rrd"), tmp_path / "seg.part003.rrd")  # another recording's part
    shutil.copy(seg.with_name("seg.part004.rrd"), tmp_path / "seg.part005.rrd")  # beyond a gap
    assert [p.name for p in segment_paths(path)] == ["seg.rrd", "seg.part002.rrd"]
    table, _ = read_recording(tmp_path / "seg.part002.rrd")
    np.testing.assert_array_equal(table["frame"], np.arange(7))
    for stray in ("seg.part003.rrd", "seg.part005.rrd"):
        with pytest.raises(InputError, match="not a segment of the run seg.rrd"):
            read_recording(tmp_path / stray)
    (tmp_path / "seg.rrd").unlink()
    with pytest.raises(InputError, match="first segment seg.rrd is missing"):
        read_recording(tmp_path / "seg.part002.rrd")


def test_a_run_named_as_a_segment_is_refused(tmp_path):
    with pytest.raises(InputError, match="must not end in .partNNN"):
        RerunRecorder(tmp_path / "walk.part002.rrd")
    assert not list(tmp_path.iterdir())


def test_a_killed_run_keeps_its_closed_segments(runs, tmp_path):
    """A writer killed in its third segment: the first two are complete; the third, cut, gives the frames
    of its complete messages, and the run reads as incomplete."""
    scene, results, _, _ = runs
    path = write_run(results, scene.frames, tmp_path / "run.rrd", SEGMENT, n=3 * SEGMENT)
    third = path.with_name("run.part003.rrd")
    data = third.read_bytes()
    third.write_bytes(data[:len(data) // 3])  # cut: what a kill in the middle of the segment leaves
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        table, meta = read_recording(path)
    n = len(table["frame"])
    assert 2 * SEGMENT <= n < 3 * SEGMENT and not meta["complete"]
    np.testing.assert_array_equal(table["frame"], np.arange(n))
    assert [s["complete"] for s in meta["segments"]] == [True, True, False]
    said = [str(w.message) for w in caught]
    assert any("run.part003.rrd" in m and f"recovered {n} frames" in m for m in said), said
    shown = run_cli("inspect", path)
    assert shown.returncode == 0, shown.stderr
    assert "3 segment files" in shown.stdout and f"incomplete, {n} frames recovered" in shown.stdout
    assert "run.part003.rrd" in shown.stdout and "complete: no" in shown.stdout


def test_inspect_lists_the_segments(runs):
    _, _, _, seg = runs
    shown = run_cli("inspect", seg.with_name("seg.part002.rrd"))
    assert shown.returncode == 0, shown.stderr
    lines = shown.stdout.splitlines()
    assert f"{N_FRAMES} frames" in lines[0] and "complete: yes" in shown.stdout
    assert "4 segment files:" in shown.stdout
    assert any("seg.part003.rrd: frames 10–14 (5)" in line and "complete: yes" in line for line in lines)


def test_gait_cycle_curves_go_into_the_run_and_its_layout_into_every_file(runs, tmp_path):
    """The report's merge: the series in the first file, the gait-cycle layout in every file (the viewer
    keeps one layout per application), the run's rows untouched, every file verified."""
    _, _, _, seg = runs
    for p in recording_files(seg):
        shutil.copy(p, tmp_path / p.name)
    run = tmp_path / "seg.rrd"
    before, _ = read_recording(run)
    rows = temporal_rows(recording_files(run))
    series = [CycleSeries("/gait_cycle/knee_flex/a/mean", np.linspace(0, 60, 101), "knee a", (0, 114, 178))]
    merge_cycle_series(tmp_path / "seg.part002.rrd", series)
    files = recording_files(run)
    assert len(files) == 4 and len({recording_id(p) for p in files}) == 1
    got = read_cycle_series(run)
    np.testing.assert_array_equal(got["/gait_cycle/knee_flex/a/mean"], series[0].values)
    after, _ = read_recording(run)
    for c in before:
        np.testing.assert_array_equal(after[c], before[c], err_msg=c)
    merged = {k: v for k, v in temporal_rows(files).items() if not k[0].startswith("/gait_cycle")}
    assert merged == rows
    from rerun.chunk import RrdReader
    for p in files:
        verify(p)
        reader = RrdReader(p)
        origins = []
        for chunk in reader.stream(store=reader.blueprints()[0]).to_chunks():
            batch = chunk.to_record_batch()
            if "ViewBlueprint:space_origin" in batch.column_names:
                origins += [v[0] for v in batch.column("ViewBlueprint:space_origin").to_pylist() if v]
        assert "/gait_cycle" in origins and "/video" in origins, (p, origins)


def test_a_report_on_a_segment_is_named_after_the_run(runs):
    """`stickgait report walk.part002.rrd` writes walk.report.html and puts the curves into walk.rrd."""
    from analysis.report import report_paths, sibling_rrd

    part = Path("/data/walk.part002.rrd")
    assert report_paths(part).html == Path("/data/walk.report.html")
    assert report_paths(part).contact == Path("/data/walk.contact.png")
    _, _, _, seg = runs
    assert sibling_rrd(recording_files(seg)[1]) == seg


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_view_serves_every_segment(runs, tmp_path):
    """`stickgait view` on one file of a segmented run serves all of them as one recording: a client
    downloading from its data server receives every frame."""
    if not RERUN.exists():
        pytest.skip("the rerun CLI is not installed")
    _, _, _, seg = runs
    grpc, web = free_port(), free_port()
    proc = subprocess.Popen([sys.executable, "-m", "stickgait", "view", seg.with_name("seg.part003.rrd"),
                             "--web-port", str(web), "--grpc-port", str(grpc)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    got, download = None, None
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if download is None or download.poll() is not None:  # (again, until the viewer's server is up)
                time.sleep(1.0)
                download = subprocess.Popen([str(RERUN), "download", f"rerun+http://127.0.0.1:{grpc}/proxy",
                                             "-o", str(tmp_path)], stdout=subprocess.DEVNULL,
                                            stderr=subprocess.DEVNULL)
            files = list(tmp_path.glob("*.rrd"))
            if files:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # the stream never ends: no footer
                    try:
                        got = segment_table(files[0])[0]["frame"]
                    except (InputError, OSError, RuntimeError, ValueError):  # still arriving
                        got = None
                if got is not None and len(got) == N_FRAMES:
                    break
            time.sleep(0.5)
    finally:
        if download is not None:
            download.kill()
            download.wait(timeout=10)
        proc.terminate()
        proc.communicate(timeout=30)
    assert got is not None
    np.testing.assert_array_equal(got, np.arange(N_FRAMES))
