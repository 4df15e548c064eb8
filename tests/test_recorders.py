"""Round trips of the recorders: what the tracker produced comes back from .mcap, .rrd and .poses.csv."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mcap")

from recorders import mcap_reader  # noqa: E402
from recorders.base import FanOut, Recorder  # noqa: E402
from recorders.mcap_sink import McapRecorder  # noqa: E402
from recorders.poses_recorder import PosesRecorder  # noqa: E402
from recorders.readers import RecoveredWarning, read_field, read_fields, read_recording  # noqa: E402
from recorders.rerun_sink import RerunRecorder  # noqa: E402
from recorders.rrd_reader import complete_prefix  # noqa: E402
from tracker.errors import InputError  # noqa: E402
from tracker.evaluation import track_scene  # noqa: E402
from tracker.figure import NODE_NAMES, POSE_COLUMNS  # noqa: E402
from tracker.scene import SceneParams, render_scene  # noqa: E402

N_FRAMES = 16
RERUN = Path(shutil.which("rerun") or Path(sys.executable).with_name("rerun"))  # the CLI in the wheel
FORMATS = ("mcap", "rrd", "poses.csv")


def meta_of(results) -> dict:
    return {"input": "rendered scene", "frame_size": [256, 240], "fps": 30.0, "stickgait_version": "test",
            "configuration": {"field": "gaussian"}, "stick_lengths": results[0].lengths}


def assert_rerun_cli_accepts(path: Path) -> None:
    """`rerun rrd verify` / `rerun mcap check` (the tools in the rerun-sdk wheel) pass on a finished file."""
    if not RERUN.exists():
        pytest.skip("the rerun CLI is not installed")
    cmd = ["rrd", "verify"] if path.suffix == ".rrd" else ["mcap", "check"]
    done = subprocess.run([str(RERUN), *cmd, str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, f"{path}: {done.stdout}{done.stderr}"


def record(results, frames, out: Path, flush_every: int = 30, **mcap_options) -> Path:
    """Write all three formats of one run to `out`.{mcap,rrd,poses.csv}; the rerun CLI checks both files."""
    with FanOut(McapRecorder(out.with_suffix(".mcap"), flush_every=flush_every, **mcap_options),
                RerunRecorder(out.with_suffix(".rrd"), flush_every=flush_every),
                PosesRecorder(out.with_suffix(".poses.csv"))) as rec:
        rec.begin(meta_of(results))
        for r, f in zip(results, frames, strict=True):
            rec.write(r, f)
    for suffix in (".mcap", ".rrd"):
        assert_rerun_cli_accepts(out.with_suffix(suffix))
    return out


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A short rendered scene, its tracking results and the three recordings of it."""
    scene = render_scene(SceneParams(n_frames=N_FRAMES))
    results = track_scene(scene)
    out = record(results, scene.frames, tmp_path_factory.mktemp("rec") / "run")
    return scene, results, out


def expected_table(results) -> dict[str, np.ndarray]:
    """The poses table straight from the in-memory results."""
    rows = [[r.index, r.time_s, r.energy, *r.nodes.ravel(), *r.alpha, *r.clinical] for r in results]
    values = np.array(rows, dtype=float)
    numeric = [c for c in POSE_COLUMNS if c != "status"]
    table = {c: values[:, k] for k, c in enumerate(numeric)}
    table["status"] = np.array([r.status for r in results])
    return table


def assert_table_equal(got: dict[str, np.ndarray], want: dict[str, np.ndarray], n: int | None = None) -> None:
    """Equal as float32 (time_s to the CSV's 6 decimals)."""
    assert tuple(got) == POSE_COLUMNS
    for c in POSE_COLUMNS:
        w = want[c] if n is None else want[c][:n]
        if c == "status":
            assert list(got[c]) == list(w)
        elif c == "time_s":  # the CSV keeps 6 decimals
            np.testing.assert_allclose(got[c], w, atol=1e-6, rtol=0)
        else:
            g, w = got[c].astype(np.float32), w.astype(np.float32)
            np.testing.assert_array_equal(np.isnan(g), np.isnan(w), err_msg=c)
            np.testing.assert_array_equal(g, w, err_msg=c)


def path_of(out: Path, fmt: str) -> Path:
    return out.parent / f"{out.name}.{fmt}"


@pytest.mark.parametrize("fmt", FORMATS)
def test_table_round_trip_is_float32_exact(run, fmt):
    _, results, out = run
    table, meta = read_recording(path_of(out, fmt))
    assert_table_equal(table, expected_table(results))
    assert meta["complete"] is True


def test_tables_are_in_input_pixels_at_a_working_scale(run, tmp_path):
    """Frames shrunk to a working size (meta 'scale' = input / working): every format's table gives the
    nodes in input pixels, the same float32 numbers from each."""
    scene, results, _ = run
    scale = 2.5
    out = tmp_path / "scaled"
    meta = {**meta_of(results), "scale": scale}
    with FanOut(McapRecorder(out.with_suffix(".mcap")), RerunRecorder(out.with_suffix(".rrd")),
                PosesRecorder(out.with_suffix(".poses.csv"), scale)) as rec:
        rec.begin(meta)
        for r, f in zip(results, scene.frames, strict=True):
            rec.write(r, f)
    want = expected_table(results)
    for c in want:
        if c[0] in "xy" and c[1:].isdigit():
            want[c] = want[c].astype(np.float32).astype(np.float64) * scale
    for fmt in FORMATS:
        table, _ = read_recording(path_of(out, fmt))
        assert_table_equal(table, want)


def test_rrd_log_lines_are_on_the_frame_timeline(run):
    """Every /log line, the run's first and last included, is temporal: one static row would hide all
    of them in the viewer's log view."""
    from recorders.rrd_reader import entity_columns, open_store
    _, results, out = run
    store = open_store(path_of(out, "rrd"))
    assert not any(True for _ in store.stream().filter(content="/log", is_static=True))
    log = entity_columns(store, "/log", "TextLog:text")["/log"]
    texts = [v[0] for v in log["values"].to_pylist()]
    assert texts[0].startswith("run started") and texts[-1] == f"run finished: {len(results)} frames"
    assert len(texts) == len(results) + 2 and log["frame"][0] == 0


@pytest.mark.parametrize("fmt", ("mcap", "rrd"))
def test_run_metadata_comes_back(run, fmt):
    _, results, out = run
    _, meta = read_recording(path_of(out, fmt))
    assert meta["input"] == "rendered scene" and meta["fps"] == 30.0 and meta["frame_size"] == [256, 240]
    np.testing.assert_allclose(meta["stick_lengths"], results[0].lengths)
    assert meta["frames_read"] == N_FRAMES


@pytest.mark.parametrize("k", (0, 7, N_FRAMES - 1))
def test_mcap_fields_are_full_precision(run, k):
    scene, results, out = run
    path, front = path_of(out, "mcap"), results[k].front
    np.testing.assert_array_equal(read_field(path, "frame", k), scene.frames[k])  # RawImage: lossless
    np.testing.assert_array_equal(read_field(path, "silhouette", k), front.silhouette)
    np.testing.assert_array_equal(read_field(path, "skeleton", k), front.skeleton)
    sigma = read_field(path, "/fields/sigma", k)
    assert sigma.dtype == np.float32
    np.testing.assert_array_equal(sigma, front.sigma)
    np.testing.assert_array_equal(read_field(path, "potential", k), front.potential)
    for node in (1, 9):
        np.testing.assert_array_equal(read_field(path, f"/dp/{NODE_NAMES[node]}", k), results[k].tables[node])


def test_rrd_fields_are_what_was_logged(run):
    scene, results, out = run
    path, k, front = path_of(out, "rrd"), 5, results[5].front
    np.testing.assert_array_equal(read_field(path, "sigma", k), front.sigma.astype(np.float16))
    np.testing.assert_array_equal(read_field(path, "potential", k), front.potential.astype(np.float16))
    np.testing.assert_array_equal(read_field(path, "silhouette", k), front.silhouette)
    np.testing.assert_array_equal(read_field(path, "/dp/hip", k), results[k].tables[6].astype(np.float32))
    frame = read_field(path, "frame", k)  # JPEG
    assert frame.shape == scene.frames[k].shape
    assert np.mean(np.abs(frame.astype(int) - scene.frames[k])) < 3


def test_rrd_angle_entities_hold_every_angle_fitted_and_predicted(run):
    """Each angle entity (names.ANGLE_GROUPS: one per plot of the layout, one of the stick angles) holds
    one series per angle and kind, named in its static SeriesLines: every frame's fitted and predicted
    angles (predicted NaN on a frame the tracker had no prediction for)."""
    from recorders import names
    from recorders.rrd_reader import entity_columns, open_store
    from tracker.figure import clinical_angles

    _, results, out = run
    store = open_store(path_of(out, "rrd"))
    columns = entity_columns(store, list(names.ANGLE_GROUPS), "Scalars:scalars")
    assert set(columns) == set(names.ANGLE_GROUPS)
    assert any(r.alpha_predicted is None for r in results) and any(r.alpha_predicted is not None
                                                                 for r in results)
    for group, cols in columns.items():
        series = names.angle_series(group)
        assert list(cols["frame"]) == [r.index for r in results]
        for r, row in zip(results, cols["values"].to_pylist(), strict=True):
            ap = None if r.alpha_predicted is None else np.asarray(r.alpha_predicted, dtype=float)
            predicted = np.full(15, np.nan) if ap is None else np.concatenate([ap, clinical_angles(ap)])
            values = {"fitted": np.concatenate([r.alpha, r.clinical]), "predicted": predicted}
            want = [values[which][names.ANGLE_NAMES.index(name)] for name, which in series]
            np.testing.assert_array_equal(np.array(row, dtype=float), want, err_msg=group)
        static = [ch.to_record_batch() for ch in store.stream().filter(content=group, is_static=True)]
        labels = [b.column("SeriesLines:names").to_pylist()[-1] for b in static
                  if "SeriesLines:names" in b.column_names]
        assert labels == [[f"{name} {which}" for name, which in series]]


def test_rrd_has_its_blueprint(run):
    from rerun.chunk import RrdReader
    assert RrdReader(path_of(run[2], "rrd")).blueprints()


def test_table_reading_decodes_no_image(run, monkeypatch):
    def refuse(*_):
        raise AssertionError("an image was decoded")

    monkeypatch.setattr(mcap_reader, "decode_image", refuse)
    monkeypatch.setattr(mcap_reader.RawImage, "FromString", refuse)
    assert not set(mcap_reader.TABLE_TOPICS) & {"/video/frame", "/fields/sigma", "/video/silhouette"}
    table, _ = read_recording(path_of(run[2], "mcap"))
    assert len(table["frame"]) == N_FRAMES


@pytest.mark.parametrize("frame_format", ("png", "jpeg"))
def test_mcap_frame_formats_round_trip(run, tmp_path, frame_format):
    """PNG frames come back exact, JPEG ones close (and smaller); the records are the same either way."""
    scene, results, out = run
    n = 4
    other = record(results[:n], scene.frames[:n], tmp_path / frame_format, frame_format=frame_format)
    for k in (0, n - 1):
        got = read_field(path_of(other, "mcap"), "frame", k)
        assert got.shape == scene.frames[k].shape and got.dtype == np.uint8
        if frame_format == "png":
            np.testing.assert_array_equal(got, scene.frames[k])
        else:
            assert np.mean(np.abs(got.astype(int) - scene.frames[k])) < 3
    assert_table_equal(read_recording(path_of(other, "mcap"))[0], expected_table(results), n)
    with pytest.raises(ValueError, match="frame_format"):
        McapRecorder(tmp_path / "bad.mcap", frame_format="tiff")


def test_rrd_chunks_follow_the_frames_not_the_clock(run, tmp_path):
    """Every per-frame entity gets one chunk per `flush_every` frames however slowly frames arrive (rerun's
    batcher cut one per entity every 200 ms tick: the file and the SDK's memory grew with wall time)."""
    import time

    from recorders import names
    from recorders.rrd_reader import open_store

    scene, results, _ = run
    n, every = 12, 4
    path = tmp_path / "slow.rrd"
    with RerunRecorder(path, flush_every=every) as rec:
        rec.begin(meta_of(results))
        for k, (r, f) in enumerate(zip(results[:n], scene.frames[:n], strict=True)):
            rec.write(r, f)
            if k in (1, 6):
                time.sleep(0.3)  # longer than the batcher's tick
    assert_rerun_cli_accepts(path)
    chunks: dict[str, int] = {}
    for chunk in open_store(path).stream().filter(is_static=False):
        chunks[chunk.entity_path] = chunks.get(chunk.entity_path, 0) + 1
    per_frame = [names.FRAME, names.SILHOUETTE, names.SIGMA, names.STICK_FITTED, names.STATUS,
                 names.angle_group("knee_flex_a"), names.dp(9)]
    assert {e: chunks.get(e) for e in per_frame} == {e: n // every for e in per_frame}
    table, _ = read_recording(path)
    assert_table_equal(table, expected_table(results), n)


def cycled(results, frames, n: int):
    """n (result, frame) pairs: the run's results repeated, renumbered and re-timed at 30 fps."""
    import copy

    for i in range(n):
        r = copy.copy(results[i % len(results)])
        r.index, r.time_s = i, i / 30.0
        yield r, frames[i % len(frames)]


def chunk_frames(path: Path, entity: str) -> list[list[int]]:
    """The frames of each temporal chunk of `entity` in a finished .rrd, in frame order."""
    from recorders.rrd_reader import open_store

    chunks = [ch.to_record_batch().column("frame").to_pylist()
              for ch in open_store(path).stream().filter(content=entity, is_static=False)]
    return sorted(chunks)


def test_rrd_rows_go_out_after_as_much_video_as_the_file_holds(run, tmp_path):
    """Without flush_every a flush comes after 1 s of video, then after as many frames as the file holds
    (so a killed run keeps ≥ half of them), at most `flush_seconds` apart; between flushes, of the image
    entities whose rows reach `chunk_bytes` the one that queued most goes out on its own, one a frame (the
    first of names.IMAGES on a tie). Here fps 4 (first flush after 4 frames), the cap 2 s = 8 frames, and
    chunk_bytes = 3 σ images (σ and potential one a frame each, the masks half, the JPEG frame < 1/10):
    28 frames give flushes after frames 4, 8, 16, 24 and the close; e.g. after frame 10 σ and potential
    both hold 3 (σ goes), after 11 potential 4, after 13 σ, silhouette and skeleton 3 each (the
    silhouette goes), after 14 σ 4 and skeleton 3.5 (σ goes: the skeleton waits for the flush)."""
    from recorders import names
    from recorders.rerun_sink import jpeg

    scene, results, _ = run
    n, sigma = 28, results[0].front.sigma.astype(np.float16).nbytes
    path = tmp_path / "schedule.rrd"
    pairs = list(cycled(results, scene.frames, n))
    with RerunRecorder(path, flush_seconds=2.0, chunk_bytes=3 * sigma) as rec:
        rec.begin({**meta_of(results), "fps": 4.0})
        for r, f in pairs:
            rec.write(r, f)
    assert_rerun_cli_accepts(path)
    assert max(len(jpeg(f, 90)) for _, f in pairs) < sigma / 10  # small enough not to move a send
    spans = [list(range(a, b)) for a, b in ((0, 4), (4, 8), (8, 16), (16, 24), (24, 28))]
    for entity in (names.STATUS, names.STICK_FITTED, names.angle_group("knee_flex_a"), names.dp(9),
                   names.FRAME, names.SKELETON):  # the JPEG frame is far below chunk_bytes
        assert chunk_frames(path, entity) == spans, entity
    expected = {
        names.SIGMA: [[0, 1, 2], [3], [4, 5, 6], [7], [8, 9, 10], [11, 12, 13, 14], [15], [16, 17, 18],
                      [19, 20, 21, 22], [23], [24, 25, 26], [27]],
        names.POTENTIAL: [list(range(a, b)) for a, b in ((0, 4), (4, 8), (8, 12), (12, 16), (16, 20),
                                                         (20, 24), (24, 28))],
        names.SILHOUETTE: [list(range(a, b)) for a, b in ((0, 4), (4, 8), (8, 14), (14, 16), (16, 22),
                                                          (22, 24), (24, 28))],
    }
    for entity, chunks in expected.items():
        assert chunk_frames(path, entity) == chunks, entity
    table, _ = read_recording(path)
    assert_table_equal(table, expected_table([r for r, _ in pairs]))
    np.testing.assert_array_equal(read_field(path, "sigma", 13), pairs[13][0].front.sigma.astype(np.float16))


def test_live_stream_follows_the_run_while_the_file_waits(run, tmp_path):
    """A live viewer gets rows every `live_every` frames from a second stream of the same recording, while
    the file keeps its own, few flushes (here: none yet). A `rerun --save` receiver stands in for the
    viewer."""
    import os
    import signal
    import socket
    import time
    import warnings

    if not RERUN.exists():
        pytest.skip("the rerun CLI is not installed")
    scene, results, _ = run
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    saved = tmp_path / "received.rrd"
    receiver = subprocess.Popen([str(RERUN), "--port", str(port), "--save", str(saved)],  # a wrapper and
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,  # the binary: stop
                                start_new_session=True)  # both by their process group
    try:
        deadline = time.monotonic() + 30
        def listening() -> bool:
            with socket.socket() as probe:
                return probe.connect_ex(("127.0.0.1", port)) == 0

        while not listening():
            assert time.monotonic() < deadline and receiver.poll() is None, "the receiver did not start"
            time.sleep(0.1)
        with RerunRecorder(tmp_path / "file.rrd", connect=f"rerun+http://127.0.0.1:{port}/proxy",
                           live_every=3) as rec:
            rec.begin(meta_of(results))
            for r, f in zip(results[:13], scene.frames[:13], strict=True):
                rec.write(r, f)
            got: list = []
            while time.monotonic() < deadline and len(got) < 12:
                time.sleep(0.3)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # the receiver's file has no footer yet
                    try:
                        got = list(read_recording(saved)[0]["frame"])
                    except InputError:  # nothing complete yet
                        pass
            assert got == list(range(12)) and rec.chunks == 0  # 4 live sends of 3 frames; the file: none
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                for k in (0, 5, 11):  # the live images are the frames' own (their rows are not reused early)
                    np.testing.assert_array_equal(read_field(saved, "sigma", k),
                                                  results[k].front.sigma.astype(np.float16))
                    np.testing.assert_array_equal(read_field(saved, "skeleton", k), results[k].front.skeleton)
        table, meta = read_recording(tmp_path / "file.rrd")
        assert list(table["frame"]) == list(range(13)) and meta["complete"]
    finally:
        os.killpg(receiver.pid, signal.SIGTERM)
        receiver.wait(timeout=30)


def test_rrd_constant_components_are_logged_once(run):
    """What every row would repeat (colormaps, the fixed frame size's image formats, the JPEG media type,
    the sticks' class, keypoint ids and radius) is one static value, not a column of every chunk: each
    component of a chunk costs footer memory until close, and building a colormap per row cost more than
    the image."""
    from recorders import names
    from recorders.rrd_reader import open_store

    store = open_store(path_of(run[2], "rrd"))
    once = {names.SIGMA: ("DepthImage:colormap", "DepthImage:format"),
            names.POTENTIAL: ("DepthImage:colormap", "DepthImage:format"),
            names.SILHOUETTE: ("SegmentationImage:format",), names.SKELETON: ("SegmentationImage:format",),
            names.FRAME: ("EncodedImage:media_type",),
            **{e: ("Points2D:class_ids", "Points2D:keypoint_ids", "Points2D:radii")
               for e in (names.STICK_FITTED, names.STICK_PREDICTED)},
            **{names.dp(k): ("DepthImage:colormap",) for k in range(len(NODE_NAMES))}}  # sizes vary
    for entity, components in once.items():
        static = set().union(*(ch.to_record_batch().column_names
                               for ch in store.stream().filter(content=entity, is_static=True)))
        temporal = set().union(*(ch.to_record_batch().column_names
                                 for ch in store.stream().filter(content=entity, is_static=False)))
        assert set(components) <= static and not set(components) & temporal, entity
    assert "DepthImage:format" in set().union(*(ch.to_record_batch().column_names for ch in
                                                 store.stream().filter(content=names.dp(3), is_static=False)))


def test_mcap_chunks_compressed_in_the_background_make_the_same_file(run, tmp_path):
    """Chunks compressed on the writer's worker thread, their images copied in on another (the default), are
    the bytes doing both on the calling thread writes, in the same order: full chunks (chunk_size 2 MB: ~2.5
    frames) and those closed by a flush (every 5 frames) alike."""
    from mcap.reader import make_reader

    scene, results, _ = run
    meta = {**meta_of(results), "start_ns": 1_700_000_000_000_000_000}
    paths = {}
    for background in (True, False):
        path = paths[background] = tmp_path / f"background_{background}.mcap"
        with McapRecorder(path, flush_every=5, chunk_size=2 << 20, background=background) as rec:
            rec.begin(meta)
            for r, f in zip(results[:24], scene.frames[:24], strict=True):
                rec.write(r, f)
    assert paths[True].read_bytes() == paths[False].read_bytes()
    with open(paths[True], "rb") as f:
        assert len(make_reader(f).get_summary().chunk_indexes) > 5  # 4 flushes and the close, and full ones
    assert_rerun_cli_accepts(paths[True])
    table, _ = read_recording(paths[True])
    assert_table_equal(table, expected_table(results[:24]), 24)


def test_mcap_writer_memory_does_not_grow_with_its_chunks(run, tmp_path):
    """The mcap Writer keeps an index of every chunk for the summary (~5 KB of Python objects each, the
    MCAP's share of a long run's growing memory); the recorder keeps them in a temporary file instead,
    and the summary still indexes every chunk."""
    import tracemalloc

    from mcap.reader import make_reader

    scene, results, _ = run
    path = tmp_path / "many_chunks.mcap"
    rec = McapRecorder(path, flush_every=2)  # a chunk every 2 frames
    marks = []
    tracemalloc.start()
    try:
        with rec:
            rec.begin(meta_of(results))
            for r, f in cycled(results, scene.frames, 60):
                rec.write(r, f)
                if r.index + 1 in (20, 60):
                    rec.writer.drain()  # a chunk compressed in the background holds its output meanwhile
                    marks.append(tracemalloc.get_traced_memory()[0])
    finally:
        tracemalloc.stop()
    per_chunk = (marks[1] - marks[0]) / 20
    assert per_chunk < 256, per_chunk  # a chunk's index record alone is ~0.5 KB
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert len(summary.chunk_indexes) == 30 and summary.statistics.chunk_count == 30
    assert_rerun_cli_accepts(path)
    table, _ = read_recording(path)
    assert list(table["frame"]) == list(range(60))


def test_freed_heap_memory_goes_back_to_the_os():
    """Blocks freed between live ones stay in glibc's arenas (resident) until trimmed: the sinks trim at
    every flush, or a long run's memory creeps up although nothing is kept."""
    from recorders.heap import release_freed_memory

    def resident_mb() -> float:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * 4096 / 1e6

    if not Path("/proc/self/statm").exists() or not release_freed_memory():
        pytest.skip("needs glibc's malloc_trim and /proc")
    blocks = [bytearray(b"x" * 60_000) for _ in range(2000)]  # 120 MB below the mmap threshold
    del blocks[::2], blocks[::2], blocks[::2]  # keep every 8th: the freed ones sit between live ones
    before = resident_mb()
    assert release_freed_memory()
    assert before - resident_mb() > 50, (before, resident_mb())
    del blocks


def cut_mcap(results, frames, tmp_path: Path) -> Path:
    """An .mcap of the run in chunks of 4 frames, cut at 60 % of its bytes (as a killed run leaves it)."""
    out = tmp_path / "cut.mcap"
    with McapRecorder(out, flush_every=4) as rec:
        rec.begin(meta_of(results))
        for r, f in zip(results, frames, strict=True):
            rec.write(r, f)
    data = out.read_bytes()
    cut = tmp_path / "cut_short.mcap"
    cut.write_bytes(data[: len(data) * 6 // 10])
    return cut


def test_truncated_mcap_yields_the_frames_of_complete_chunks(run, tmp_path):
    scene, results, _ = run
    cut = cut_mcap(results, scene.frames, tmp_path)
    with pytest.warns(RecoveredWarning, match=r"recovered \d+ frames"):
        table, meta = read_recording(cut)
    n = len(table["frame"])
    assert 0 < n < N_FRAMES and meta["complete"] is False and meta["frames_read"] == n
    assert_table_equal(table, expected_table(results), n)
    assert meta["fps"] == 30.0


def test_truncated_rrd_yields_the_frames_before_the_cut(run, tmp_path):
    """A .rrd cut anywhere (a killed writer leaves no footer) gives every frame of its complete messages."""
    scene, results, _ = run
    path = tmp_path / "whole.rrd"
    with RerunRecorder(path, flush_every=4) as rec:
        rec.begin(meta_of(results))
        for r, f in zip(results, scene.frames, strict=True):
            rec.write(r, f)
    data = path.read_bytes()
    counts = []
    # the layout and the static values (colormaps, formats, series styles) fill the first ~25 % of the file:
    # cuts at 40 % and 70 % fall after the first and the third flush of 4 frames; the last inside the footer
    for size in (len(data) * 4 // 10, len(data) * 7 // 10, len(data) - 100):
        cut = tmp_path / f"cut_{size}.rrd"
        cut.write_bytes(data[:size])
        with pytest.warns(RecoveredWarning, match=r"recovered \d+ frames"):
            table, meta = read_recording(cut)
        n = len(table["frame"])
        assert 0 < n <= N_FRAMES and n % 4 == 0, n  # whole flushes of 4 frames
        assert meta["complete"] is False and meta["frames_read"] == n and meta["fps"] == 30.0
        assert_table_equal(table, expected_table(results), n)
        k = n - 1  # the fields of the last recovered frame are there too
        np.testing.assert_array_equal(read_field(cut, "sigma", k), results[k].front.sigma.astype(np.float16))
        counts.append(n)
        end, _, _ = complete_prefix(cut)  # the same file cut between messages is read in place
        cut.write_bytes(data[:end])
        with pytest.warns(RecoveredWarning, match=f"recovered {n} frames"):
            assert list(read_recording(cut)[0]["frame"]) == list(range(n))
    assert counts[0] < counts[1] < counts[2] == N_FRAMES


def zeroed_in_a_chunk_of(path: Path, topic: str) -> bytes:
    """The .mcap's bytes with 64 zeroed in the middle of the first chunk holding `topic` (its CRC fails)."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    channel = next(c for c, ch in summary.channels.items() if ch.topic == topic)
    chunk = next(c for c in summary.chunk_indexes if channel in c.message_index_offsets)
    data = bytearray(path.read_bytes())
    at = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[at: at + 64] = bytes(64)
    return bytes(data)


def damaged_files(run, tmp_path, topic: str) -> list[Path]:
    """Files a reader of `topic` must refuse ("zeroed.mcap": a chunk holding `topic` is damaged)."""
    out = run[2]
    files = {"zeroed.mcap": zeroed_in_a_chunk_of(path_of(out, "mcap"), topic),
             "junk.mcap": b"not an mcap" * 50, "junk.rrd": b"not an rrd" * 50, "empty.mcap": b"",
             "junk.poses.csv": b"a,b\n1,2\n",
             "cut.rrd": path_of(out, "rrd").read_bytes()[:5000], "notes.txt": b"hello"}
    paths = []
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
        paths.append(tmp_path / name)
    return [*paths, tmp_path / "missing.mcap"]


def test_damaged_or_foreign_files_give_one_line_input_errors(run, tmp_path):
    for path in damaged_files(run, tmp_path, "/track/status"):
        with pytest.raises(InputError) as err:
            read_recording(path)
        assert "\n" not in str(err.value) and str(path) in str(err.value), path


def test_mcap_images_can_be_in_chunks_of_their_own(run, tmp_path):
    """separate_images=True: the table's records and the images are in separate chunks, so reading the
    table decompresses no image chunk, and a damaged image chunk leaves the table whole (by default the
    table's records share chunks with the images and such damage makes the file unreadable)."""
    from mcap.reader import make_reader

    from recorders import names

    scene, results, _ = run
    path = tmp_path / "separate.mcap"
    with McapRecorder(path, flush_every=4, separate_images=True) as rec:
        rec.begin(meta_of(results))
        for r, f in zip(results, scene.frames, strict=True):
            rec.write(r, f)
    assert_rerun_cli_accepts(path)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    images = {c for c, ch in summary.channels.items() if ch.topic in names.IMAGES}
    kinds = [bool(images & c.message_index_offsets.keys()) for c in summary.chunk_indexes]
    assert all(not (images & c.message_index_offsets.keys()) or c.message_index_offsets.keys() <= images
               for c in summary.chunk_indexes)
    assert kinds.count(True) == kinds.count(False) == N_FRAMES // 4  # two chunks a flush
    np.testing.assert_array_equal(read_field(path, "sigma", 9), results[9].front.sigma)
    damaged = tmp_path / "damaged_images.mcap"
    damaged.write_bytes(zeroed_in_a_chunk_of(path, names.SIGMA))
    table, _ = read_recording(damaged)
    assert_table_equal(table, expected_table(results))
    with pytest.raises(InputError):
        read_fields(damaged, "sigma", range(N_FRAMES))


def test_missing_field_is_an_input_error(run):
    with pytest.raises(InputError, match="no /fields/sigma at frame 999"):
        read_field(path_of(run[2], "mcap"), "sigma", 999)
    with pytest.raises(InputError):
        read_field(path_of(run[2], "poses.csv"), "sigma", 0)


@pytest.fixture(scope="module")
def small_chunks(run, tmp_path_factory):
    """The run recorded again in many chunks (.mcap ~1 MiB chunks, both formats flushed every 4 frames)."""
    scene, results, _ = run
    return record(results, scene.frames, tmp_path_factory.mktemp("chunks") / "run", flush_every=4,
                  chunk_size=1 << 20)


ABSENT = (N_FRAMES, N_FRAMES + 40, -1)  # frames no recording of the run holds


@pytest.mark.parametrize("fmt", ("mcap", "rrd"))
@pytest.mark.parametrize("name", ("frame", "sigma", "/dp/hip"))
def test_read_fields_equals_read_field_frame_by_frame(run, small_chunks, fmt, name):
    """Many frames in one pass: the same arrays as read_field and as logged; absent frames are absent."""
    scene, results, _ = run
    path, frames = path_of(small_chunks, fmt), [N_FRAMES - 1, 0, 5, 6, 11]
    got = read_fields(path, name, [*frames, *ABSENT])
    assert list(got) == sorted(frames)
    for k in frames:
        np.testing.assert_array_equal(got[k], read_field(path, name, k))
        assert got[k].dtype == read_field(path, name, k).dtype
        if name == "sigma":
            sigma = results[k].front.sigma
            np.testing.assert_array_equal(got[k], sigma if fmt == "mcap" else sigma.astype(np.float16))
        elif name == "frame" and fmt == "mcap":
            np.testing.assert_array_equal(got[k], scene.frames[k])  # RawImage: lossless
        elif name == "frame":
            assert np.mean(np.abs(got[k].astype(int) - scene.frames[k])) < 3  # JPEG
        else:
            np.testing.assert_array_equal(got[k], results[k].tables[6].astype(got[k].dtype))
    assert read_fields(path, name, ABSENT) == {} and read_fields(path, name, []) == {}


def test_mcap_read_fields_decompresses_only_the_chunks_of_the_wanted_frames(run, small_chunks, monkeypatch):
    """The chunk indexes' time ranges pick the chunks; if the frame → log time mapping proves wrong (here
    shifted by 3 frames) the other chunks are read too, and the frames still come back."""
    from mcap.reader import make_reader

    scene, _, _ = run
    path = path_of(small_chunks, "mcap")
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    channel = next(c for c, ch in summary.channels.items() if ch.topic == "/video/frame")
    holding = sum(channel in c.message_index_offsets for c in summary.chunk_indexes)
    reads = []
    real_read = mcap_reader.read_chunk
    monkeypatch.setattr(mcap_reader, "read_chunk", lambda f, c: reads.append(c) or real_read(f, c))
    wanted = [2, 9]
    got = read_fields(path, "frame", [*wanted, N_FRAMES + 40])
    assert list(got) == wanted and holding >= 8, holding
    assert len(reads) <= 2 * len(wanted) < holding  # a frame's messages may straddle two chunks
    reads.clear()
    assert read_fields(path, "frame", ABSENT) == {} and len(reads) == 1  # one chunk confirms the mapping
    real_time = mcap_reader.expected_log_time
    monkeypatch.setattr(mcap_reader, "expected_log_time", lambda meta, k: real_time(meta, k + 3))
    reads.clear()
    got = read_fields(path, "frame", wanted)
    assert list(got) == wanted and len(reads) > 2 * len(wanted)
    for k in wanted:
        np.testing.assert_array_equal(got[k], scene.frames[k])


def test_read_fields_of_a_truncated_mcap_gives_the_recovered_frames(run, tmp_path):
    scene, results, _ = run
    cut = cut_mcap(results, scene.frames, tmp_path)
    with pytest.warns(RecoveredWarning):
        n = len(read_recording(cut)[0]["frame"])
    got = read_fields(cut, "sigma", range(N_FRAMES))
    assert n <= len(got) < N_FRAMES and list(got) == list(range(len(got)))
    for k, sigma in got.items():
        np.testing.assert_array_equal(sigma, results[k].front.sigma)


def test_read_fields_of_damaged_files_are_one_line_input_errors(run, tmp_path):
    for path in damaged_files(run, tmp_path, "/video/frame"):
        if path.name == "cut.rrd":
            continue  # a .rrd cut short is read up to the cut (absent frames are absent)
        with pytest.raises(InputError) as err:
            read_fields(path, "frame", range(N_FRAMES))
        assert "\n" not in str(err.value) and str(path) in str(err.value), path


class Failing(Recorder):
    def __init__(self) -> None:
        self.closed = False

    def write(self, result, frame) -> None:
        pass

    def close(self) -> None:
        self.closed = True
        raise OSError("disk full")


def test_fanout_closes_every_recorder_even_when_one_fails(tmp_path):
    bad, good = Failing(), Failing()
    with pytest.raises(OSError, match="disk full"), FanOut(bad, good):
        pass
    assert bad.closed and good.closed
