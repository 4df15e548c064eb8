"""`stickgait report` end to end on a short rendered walk tracked the way a user would (scene → track):
the same numbers from .mcap, .rrd and .poses.csv, the gait-cycle series in the merged .rrd, a report
for a recording without a complete cycle, one-line errors for damaged ones, and the page in Chromium."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import run_cli

import stickgait
from analysis.gait import analyse
from analysis.report import make_report, report_paths
from analysis.rerun_cycles import cycle_series
from recorders.readers import read_recording
from recorders.rerun_cycles import ROOT, read_cycle_series, verify
from recorders.rrd_reader import END, FILE_HEADER, MESSAGE_HEADER

SUFFIXES = (".rrd", ".poses.csv", ".mcap")
# 70 frames at 30 fps, 105 steps/min (34.3-frame stride) starting at 80 % of leg a's cycle: heel strikes
# of leg a near frames 7 and 41, of leg b near 24 and 58, so each leg has one complete cycle inside.
WALK = ("--frames", "70", "--start-phase", "0.8", "--seed", "3")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def track(tmp: Path, name: str, *scene_args: str) -> Path:
    """Render a scene and track it with every recorder on; returns <tmp>/<name> (no suffix)."""
    scene = tmp / f"{name}_scene"
    done = run_cli("scene", scene, *scene_args)
    assert done.returncode == 0, done.stderr
    done = run_cli("track", scene, "--out", tmp, "--name", name)
    assert done.returncode == 0, done.stderr
    return tmp / name


def shared_track(tmp_path_factory, name: str, *scene_args: str) -> Path:
    """track() once per test session, shared by the xdist workers (the first one tracks, the rest wait)."""
    root = tmp_path_factory.getbasetemp().parent / f"report_{name}"
    root.mkdir(parents=True, exist_ok=True)
    done, failed = root / "done", root / "failed"
    try:
        os.close(os.open(root / "lock", os.O_CREAT | os.O_EXCL))
    except FileExistsError:
        deadline = time.monotonic() + 600
        while not (done.exists() or failed.exists()) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert done.exists(), f"the worker tracking {name} failed or took too long"
        return root / name
    try:
        out = track(root, name, *scene_args)
    except BaseException:
        failed.touch()
        raise
    done.touch()
    return out


@pytest.fixture(scope="module")
def walk(tmp_path_factory) -> Path:
    return shared_track(tmp_path_factory, "walk", *WALK)


@pytest.fixture(scope="module")
def short(tmp_path_factory) -> Path:
    """12 frames: no complete gait cycle."""
    return shared_track(tmp_path_factory, "short", "--frames", "12", "--seed", "2")


def cli(capsys, *args) -> tuple[int, str, str]:
    """stickgait's main() in this process (no interpreter start-up): (exit status, stdout, stderr)."""
    status = stickgait.main([str(a) for a in args])
    out = capsys.readouterr()
    return status, out.out, out.err


def copy_run(base: Path, dest: Path) -> Path:
    """The three recordings of a run copied to dest (reports may rewrite the .rrd)."""
    dest.mkdir(parents=True, exist_ok=True)
    for s in SUFFIXES:
        shutil.copy(base.with_name(base.name + s), dest / (base.name + s))
    return dest / base.name


def numbers(path: Path) -> dict:
    """The report JSON without what names the file it came from."""
    d = json.loads(path.read_text())
    return {k: v for k, v in d.items() if k not in ("source", "meta")}


def test_same_numbers_from_every_format(walk, tmp_path):
    base = copy_run(walk, tmp_path / "run")
    results = {}
    for s in SUFFIXES:  # (the .mcap last: it reads frames for the contact sheet slowest)
        rec = base.with_name(base.name + s)
        result = make_report(rec, tmp_path / s.strip(".") / "r.report.html", update_rrd=False)
        results[s] = numbers(result.paths.json)
    assert results[".mcap"]["quality"]["cycles_used"] >= 2, results[".mcap"]["messages"]
    assert results[".mcap"] == results[".rrd"] == results[".poses.csv"]


def test_report_files_and_contents(walk, tmp_path, capsys):
    base = copy_run(walk, tmp_path / "run")
    status, out, _ = cli(capsys, "report", base.with_name("walk.rrd"), "--height", "1.75")
    assert status == 0
    paths = report_paths(base.with_name("walk.rrd"))
    assert paths.html == tmp_path / "run" / "walk.report.html"
    for p in (paths.html, paths.json, paths.contact):
        assert p.is_file() and str(p) in out, p
    for name in ("cycles", "timeseries", "sticks"):
        assert (paths.figures / f"{name}.png").stat().st_size > 5000
        assert (paths.figures / f"{name}.svg").read_text().lstrip().startswith("<?xml")
    page = paths.html.read_text()
    assert "http://" not in page.replace("http://www.w3.org", "") and "https://" not in page
    assert page.count("src='data:image/png;base64,") == 4  # three figures and the contact sheet
    ga = json.loads(paths.json.read_text())
    metric = {p["name"]: p for p in ga["parameters"]}
    assert "stride_length_m" in metric and metric["stride_length_m"]["value"] > 0
    for p in ga["parameters"]:  # every parameter shows up in the table with its n
        assert f"<td class=\"num\">{p['n']}</td>" in page
    assert f"<b>{ga['scores']['GPS']:.1f}</b>" in page
    assert "No complete gait cycle" not in page
    assert "no frame image" not in out and "holds no video frames" not in out


def test_no_complete_cycle_says_so(short, tmp_path, capsys):
    base = copy_run(short, tmp_path / "run")
    status, out, _ = cli(capsys, "report", base.with_name("short.poses.csv"))
    assert status == 0
    paths = report_paths(base.with_name("short.poses.csv"))
    page = paths.html.read_text()
    assert "No complete gait cycle" in page
    assert "no complete gait cycle" in " ".join(json.loads(paths.json.read_text())["messages"])
    sheet = cv2.imread(str(paths.contact))
    assert sheet is not None and sheet.shape[0] > 200  # figures on a blank canvas, with a note
    assert "holds no video frames" in out
    assert f"no complete gait cycle: nothing added to {base.with_name('short.rrd')}" in out


def assert_one_line_error(status, err, *fragments):
    assert status == 2
    err = err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert err.startswith("stickgait: error: ")
    for f in fragments:
        assert f in err, err


def test_damaged_recordings_are_one_line_errors(walk, tmp_path, capsys):
    data = walk.with_name("walk.rrd").read_bytes()
    (tmp_path / "cut.rrd").write_bytes(data[: len(data) // 3])
    assert_one_line_error(*cli(capsys, "report", tmp_path / "cut.rrd")[::2], "cut.rrd")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x00 not a recording \xff" * 40)
    assert_one_line_error(*cli(capsys, "report", junk)[::2], "junk.mcap")
    bad_csv = tmp_path / "bad.poses.csv"
    bad_csv.write_text("a,b,c\n1,2,3\n")
    assert_one_line_error(*cli(capsys, "report", bad_csv)[::2], "bad.poses.csv", "not a poses table")
    negative = cli(capsys, "report", walk.with_name("walk.mcap"), "--height", "-1")
    assert_one_line_error(*negative[::2], "--height")
    # Through the real console program once: a cut MCAP is read up to its last complete chunk, so it gets
    # a report of those frames and a one-line warning.
    data = walk.with_name("walk.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    done = run_cli("report", cut, "--no-rrd")
    assert done.returncode == 0, done.stderr
    assert done.stderr.startswith("stickgait: warning: ") and "Traceback" not in done.stderr
    frames = json.loads(report_paths(cut).json.read_text())["quality"]["frames"]
    assert 0 < frames < 70, frames


def test_gait_cycle_series_in_the_merged_rrd(walk, tmp_path):
    base = copy_run(walk, tmp_path / "run")
    rrd = base.with_name("walk.rrd")
    before, meta_before = read_recording(rrd)
    for _ in range(2):  # a second report replaces the series, it does not add a second copy
        result = make_report(base.with_name("walk.poses.csv"), update_rrd=True)
    assert result.rrd == rrd
    verify(rrd)
    expected = {s.entity: s.values for s in cycle_series(result.analysis)}
    assert len(expected) >= 2 * 3 * 3 + 3 * 3  # mean, ±SD for 3 angles × 2 legs, and the normal bands
    assert any(e.endswith("/a/mean") for e in expected)
    assert any(e.endswith("/normal/plus_sd") for e in expected)
    got = read_cycle_series(rrd)
    assert set(got) == set(expected) and all(e.startswith(ROOT) for e in got)
    for entity, values in expected.items():
        np.testing.assert_array_equal(got[entity], values, err_msg=entity)
    knee = result.analysis.cycles["a"]
    np.testing.assert_array_equal(got[f"{ROOT}/knee_flex/a/mean"], knee.mean["knee_flex_a"])
    after, meta_after = read_recording(rrd)  # the run itself is untouched
    assert meta_after == meta_before and set(after) == set(before)
    for k in before:
        np.testing.assert_array_equal(after[k], before[k], err_msg=k)
    from rerun.chunk import RrdReader
    reader = RrdReader(rrd)
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1
    original = RrdReader(walk.with_name("walk.rrd")).recordings()[0]
    assert reader.recordings()[0].recording_id == original.recording_id
    origins = []  # the layout has a view of the gait-cycle curves, beside the run's own views
    for chunk in reader.stream(store=reader.blueprints()[0]).to_chunks():
        batch = chunk.to_record_batch()
        if "ViewBlueprint:space_origin" in batch.column_names:
            origins += [v[0] for v in batch.column("ViewBlueprint:space_origin").to_pylist() if v]
    assert ROOT in origins and "/video" in origins, origins


def test_sibling_rrd_of_another_run_is_left_alone(walk, short, tmp_path):
    base = copy_run(walk, tmp_path / "run")
    shutil.copy(short.with_name("short.rrd"), base.with_name("walk.rrd"))
    size = base.with_name("walk.rrd").stat().st_size
    result = make_report(base.with_name("walk.poses.csv"))
    assert result.rrd is None and "another run" in result.rrd_note
    assert base.with_name("walk.rrd").stat().st_size == size
    data = walk.with_name("walk.rrd").read_bytes()  # a damaged sibling: the report is still written
    base.with_name("walk.rrd").write_bytes(data[: len(data) // 2])
    result.paths.html.unlink()
    result = make_report(base.with_name("walk.poses.csv"))
    assert result.rrd is None and "not added" in result.rrd_note and "walk.rrd" in result.rrd_note
    assert result.paths.html.is_file()
    assert base.with_name("walk.rrd").read_bytes() == data[: len(data) // 2]


RRD_CHUNK = 2  # message kind of a data chunk (1: store info, 3: blueprint activation)


def rrd_chunks(data: bytes) -> list[tuple[int, int]]:
    """(payload offset, payload length) of every data chunk of a .rrd stream (rrd_reader's framing)."""
    out, offset = [], FILE_HEADER
    while offset + MESSAGE_HEADER.size <= len(data):
        kind, length = MESSAGE_HEADER.unpack_from(data, offset)
        if kind == END:
            break
        if kind == RRD_CHUNK:
            out.append((offset + MESSAGE_HEADER.size, length))
        offset += MESSAGE_HEADER.size + length
    return out


def test_rrd_damaged_inside_a_chunk_is_left_alone(walk, tmp_path):
    """Bytes flipped inside the sibling .rrd's chunks: the report is written, the damaged file untouched
    (rerun's decoder can abort the process on such a chunk, so it is verified in a subprocess first)."""
    base = copy_run(walk, tmp_path / "run")
    rrd = base.with_name("walk.rrd")
    data = walk.with_name("walk.rrd").read_bytes()
    # An image chunk's pixels carry no checksum (damage there just shows as noise): flip bytes in the
    # middle of the three smallest chunks, scalar and text ones, where decoding must notice.
    small = sorted(rrd_chunks(data), key=lambda m: m[1])[:3]
    assert small
    refused = 0
    for start, length in small:
        damaged = bytearray(data)
        at = start + length // 4
        n = min(64, length // 2)
        damaged[at: at + n] = bytes(b ^ 0xFF for b in damaged[at: at + n])
        rrd.write_bytes(bytes(damaged))
        result = make_report(base.with_name("walk.poses.csv"))
        assert result.paths.html.is_file()
        if result.rrd is None:
            refused += 1
            assert "not added" in result.rrd_note and rrd.read_bytes() == bytes(damaged)
        else:
            verify(rrd)
    assert refused >= 1


def test_report_paths(tmp_path):
    for rec in ("walk.mcap", "walk.rrd", "walk.poses.csv"):
        p = report_paths(tmp_path / rec)
        assert (p.html, p.json, p.figures, p.contact) == (
            tmp_path / "walk.report.html", tmp_path / "walk.report.json", tmp_path / "walk.report_figures",
            tmp_path / "walk.contact.png")
    (tmp_path / "out").mkdir()
    inside = report_paths(tmp_path / "walk.mcap", tmp_path / "out")
    assert inside.html == tmp_path / "out" / "walk.report.html"
    p = report_paths(tmp_path / "walk.mcap", tmp_path / "elsewhere" / "trial.html")
    assert p.json == tmp_path / "elsewhere" / "trial.json" and p.contact.parent == tmp_path / "elsewhere"


chromium_only = pytest.mark.skipif(CHROMIUM is None,
                                   reason="chromium is not installed (apt-get install chromium)")


def chromium(url: str, profile: Path, *args: str) -> subprocess.CompletedProcess:
    """Headless Chromium with everything that would reach the network switched off."""
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={profile}", *args, url]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


@chromium_only
def test_report_in_a_real_browser(walk, tmp_path):
    base = copy_run(walk, tmp_path / "run")
    result = make_report(base.with_name("walk.rrd"))
    page = result.paths.html.read_text()
    # A copy of the page that writes every image's decoded width into the DOM once loaded.
    probe = ("<script>window.addEventListener('load',()=>{document.body.setAttribute('data-widths',"
             "Array.from(document.images).map(i=>i.complete?i.naturalWidth:0).join(','))})</script>")
    probed = result.paths.html.with_name("probe.html")
    probed.write_text(page.replace("</body>", probe + "</body>"))
    done = chromium(probed.as_uri(), tmp_path / "profile1", "--virtual-time-budget=5000", "--dump-dom")
    assert done.returncode == 0, done.stderr[-2000:]
    dom = done.stdout
    assert "Gait report" in dom and "data-widths=" in dom, dom[:500]
    widths = [int(w) for w in dom.split('data-widths="', 1)[1].split('"', 1)[0].split(",")]
    assert len(widths) == 4 and min(widths) > 0, widths
    shot = tmp_path / "shot.png"
    done = chromium(result.paths.html.as_uri(), tmp_path / "profile2", "--window-size=1100,1400",
                    f"--screenshot={shot}", "--hide-scrollbars")
    assert done.returncode == 0 and shot.is_file(), done.stderr[-2000:]
    image = cv2.imread(str(shot), cv2.IMREAD_GRAYSCALE)
    assert image.shape == (1400, 1100)
    assert image.std() > 20 and (image < 100).mean() > 0.005  # text and plots, not a blank page


def test_analysis_is_what_the_report_shows(walk):
    ga = analyse(walk.with_name("walk.poses.csv"))
    from analysis import plots
    fig = plots.cycles_figure(ga)
    knee = next(ax for ax in fig.axes if ax.get_title() == "Knee flexion")
    drawn = [line.get_ydata() for line in knee.get_lines() if line.get_color() == plots.LEG_COLOURS["a"]]
    assert any(np.array_equal(y, ga.cycles["a"].mean["knee_flex_a"]) for y in drawn)
    normal = [line.get_ydata() for line in knee.get_lines() if line.get_linestyle() == "--"]
    assert any(np.array_equal(y, ga.normal["knee_flex"][0]) for y in normal)
    strip = plots.stick_strip_figure(ga)
    k = int(np.ceil(len(ga.frame) / 16))
    heads = [p for p in strip.axes[0].patches]
    tracked = [i for i in range(0, len(ga.frame), k) if np.isfinite(ga.nodes[i]).all()]
    assert len(heads) == len(tracked)


def test_contact_sheet_shows_frames_and_figures(walk):
    from analysis.contact_sheet import GAP, HEADER_H, TILE_H, bgr, contact_sheet, sample_rows
    from analysis.plots import LEG_COLOURS
    from recorders.readers import read_field

    rows = sample_rows(70)
    assert len(rows) == 20 and rows[0] == 0 and rows[-1] == 69 and np.ptp(np.diff(rows)) <= 1
    for suffix in (".rrd", ".poses.csv"):
        rec = walk.with_name("walk" + suffix)
        ga = analyse(rec)
        sheet, note = contact_sheet(ga, rec)
        assert (note is None) == (suffix == ".rrd"), note
        assert sheet.shape[0] == HEADER_H + 4 * (TILE_H + GAP) + GAP  # 20 tiles, 5 columns
        width = (sheet.shape[1] - GAP) // 5 - GAP
        frame0 = read_field(walk.with_name("walk.rrd"), "frame", 0)
        both = 0
        for k in range(20):
            r, c = divmod(k, 5)
            tile = sheet[HEADER_H + GAP + r * (TILE_H + GAP):][:TILE_H, GAP + c * (width + GAP):][:, :width]
            # Every figure is drawn, legs in their colours (one may hide the other where they cross).
            legs = [(np.abs(tile.astype(int) - bgr(LEG_COLOURS[leg])).sum(axis=2) < 40).sum() for leg in "ab"]
            assert max(legs) > 30, (suffix, k, legs)
            both += min(legs) > 30
            middle = tile[20:-20].reshape(-1, 3).astype(float)
            if suffix == ".rrd":  # the video frame behind the figure: its background colour
                assert np.abs(np.median(middle, axis=0) - np.median(frame0.reshape(-1, 3), axis=0)).max() < 40
            else:
                assert (np.median(middle, axis=0) >= 245).all()
        assert both >= 10, both  # the legs are apart most of the time


def test_demo_end_to_end(tmp_path):
    done = run_cli("demo", "--out", tmp_path)
    assert done.returncode == 0, done.stderr
    root = tmp_path / "demo"
    outputs = [root / n for n in ("demo.rrd", "demo.mcap", "demo.poses.csv", "demo.report.html",
                                  "demo.report.json", "demo.contact.png")]
    for p in outputs:
        assert p.is_file() and str(p) in done.stdout, p
    assert f"stickgait view {root / 'demo.rrd'}" in done.stdout and "Foxglove" in done.stdout
    ga = json.loads((root / "demo.report.json").read_text())
    assert ga["quality"]["cycles_used"] >= 2 and ga["quality"]["ok"] == 90
    verify(root / "demo.rrd")
    assert any(e.endswith("/knee_flex/a/mean") for e in read_cycle_series(root / "demo.rrd"))
