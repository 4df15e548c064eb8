"""An interrupted `stickgait track` (Ctrl-C or SIGTERM) leaves recordings that open and hold every frame; a
killed one (SIGKILL) leaves files the readers recover. The .rrd as one file and as segment files."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT

from recorders.readers import read_recording, recording_files
from tracker.scene import SceneParams, render_scene, write_scene

RERUN = Path(shutil.which("rerun") or Path(sys.executable).with_name("rerun"))
SEGMENT = 20  # frames of a .rrd segment where the run is split (--rrd-segment-minutes), at the scene's 30 fps
SEGMENTED = ("--rrd-segment-minutes", str(SEGMENT / 30 / 60))


@pytest.fixture(scope="module")
def long_scene(tmp_path_factory):
    out = tmp_path_factory.mktemp("long")
    write_scene(render_scene(SceneParams(n_frames=240)), out)
    return out


def track_until(scene_dir: Path, out: Path, rows: int, *options: str) -> subprocess.Popen:
    """Start `stickgait track` on a scene and return once its poses table has `rows` rows."""
    cmd = [sys.executable, "-m", "stickgait", "track", str(scene_dir), "--out", str(out), "--name", "run",
           *options]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    csv = out / "run.poses.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if csv.exists() and len(csv.read_text().splitlines()) > rows:
            break
        time.sleep(0.1)
    assert proc.poll() is None, "the run ended before it could be stopped"
    return proc


def verify(path: Path) -> None:
    cmd = ["rrd", "verify"] if path.suffix == ".rrd" else ["mcap", "check"]
    done = subprocess.run([str(RERUN), *cmd, str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.mark.parametrize(("sig", "segmented"), [(signal.SIGINT, False), (signal.SIGTERM, False),
                                                (signal.SIGTERM, True)])  # both signals stop alike
def test_interrupted_run_keeps_every_frame(long_scene, tmp_path, sig, segmented):
    """Stopped after ≥ 15 frames (≥ 45 with .rrd segments of 20 frames: three files or more), every file
    is complete, holds every frame recorded, and passes the rerun CLI's checks, each .rrd segment too."""
    proc = track_until(long_scene, tmp_path, 45 if segmented else 15, *(SEGMENTED if segmented else ()))
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "stickgait: interrupted"
    frames = {}
    for suffix in (".poses.csv", ".mcap", ".rrd"):
        table, meta = read_recording(tmp_path / f"run{suffix}")
        frames[suffix] = table["frame"]
        assert meta.get("complete", True), suffix
    n = len(frames[".poses.csv"])
    assert (45 if segmented else 15) <= n < 240
    for suffix, got in frames.items():
        assert np.array_equal(got, np.arange(n)), suffix
    segments = recording_files(tmp_path / "run.rrd")
    assert len(segments) == (-(-n // SEGMENT) if segmented else 1), [p.name for p in segments]
    for path in [*segments, tmp_path / "run.mcap"]:
        verify(path)


def test_killed_run_leaves_files_the_readers_recover(long_scene, tmp_path):
    """SIGKILL allows no cleanup: the frames flushed so far (every 30) come back from the .mcap and the .rrd,
    the readers say so, and `stickgait inspect` reports them instead of failing."""
    import warnings

    from conftest import run_cli

    from recorders.readers import RecoveredWarning

    proc = track_until(long_scene, tmp_path, 70)
    proc.kill()
    proc.communicate(timeout=60)
    poses, _ = read_recording(tmp_path / "run.poses.csv")
    for suffix in (".mcap", ".rrd"):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            table, meta = read_recording(tmp_path / f"run{suffix}")
        n = len(table["frame"])
        # frames 0…69 were written before the kill (the CSV had 70 rows): the flushes at 30 and 60 were done;
        # the .rrd holds whole flushes only (the MCAP also closes a chunk whenever one reaches its size)
        assert n >= 60 and np.array_equal(table["frame"], np.arange(n)), (suffix, n)
        assert suffix == ".mcap" or n % 30 == 0, n
        assert not meta["complete"] and meta["fps"] == 30.0, suffix
        assert any(issubclass(w.category, RecoveredWarning) and f"{n} frames" in str(w.message)
                   for w in caught), suffix
        np.testing.assert_array_equal(table["status"], poses["status"][:n], err_msg=suffix)
        for column in ("x9", "knee_flex_a"):  # the CSV's values (float32) of the same frames
            got, want = (t[column][:n].astype(np.float32) for t in (table, poses))
            np.testing.assert_array_equal(got, want, err_msg=f"{suffix} {column}")
        shown = run_cli("inspect", tmp_path / f"run{suffix}")
        assert shown.returncode == 0, shown.stderr
        assert f"{n} frames" in shown.stdout and f"incomplete, {n} frames recovered" in shown.stdout


def test_killed_segmented_run_keeps_its_closed_segments(long_scene, tmp_path):
    """SIGKILL in the fourth .rrd segment (after ≥ 70 frames, segments of 20): the three closed segments are
    complete files, the one being written holds its flushes (none yet: the next one would be at its end), so
    whole segments come back, the run reads as incomplete and `stickgait inspect` says so."""
    import warnings

    from conftest import run_cli

    proc = track_until(long_scene, tmp_path, 70, "--no-mcap", *SEGMENTED)
    proc.kill()
    proc.communicate(timeout=60)
    poses, _ = read_recording(tmp_path / "run.poses.csv")
    segments = recording_files(tmp_path / "run.rrd")
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        table, meta = read_recording(segments[-1])  # any segment gives the whole run
    n = len(table["frame"])
    assert n >= 60 and n % SEGMENT == 0 and np.array_equal(table["frame"], np.arange(n)), n
    assert not meta["complete"] and [s["complete"] for s in meta["segments"]][:-1] == [True] * (n // SEGMENT)
    np.testing.assert_array_equal(table["status"], poses["status"][:n])
    for path in segments[:n // SEGMENT]:
        verify(path)
    shown = run_cli("inspect", tmp_path / "run.rrd")
    assert shown.returncode == 0, shown.stderr
    assert f"incomplete, {n} frames recovered" in shown.stdout
    assert f"{len(segments)} segment files" in shown.stdout
