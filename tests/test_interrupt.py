"""An interrupted `stickgait track` (Ctrl-C or SIGTERM) leaves recordings that open and hold every frame."""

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

from recorders.readers import read_recording
from tracker.scene import SceneParams, render_scene, write_scene

RERUN = Path(shutil.which("rerun") or Path(sys.executable).with_name("rerun"))


@pytest.fixture(scope="module")
def long_scene(tmp_path_factory):
    out = tmp_path_factory.mktemp("long")
    write_scene(render_scene(SceneParams(n_frames=240)), out)
    return out


def track_until(scene_dir: Path, out: Path, rows: int) -> subprocess.Popen:
    """Start `stickgait track` on a scene and return once its poses table has `rows` rows."""
    cmd = [sys.executable, "-m", "stickgait", "track", str(scene_dir), "--out", str(out), "--name", "run"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    csv = out / "run.poses.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if csv.exists() and len(csv.read_text().splitlines()) > rows:
            break
        time.sleep(0.1)
    assert proc.poll() is None, "the run ended before it could be stopped"
    return proc


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_run_keeps_every_frame(long_scene, tmp_path, sig):
    proc = track_until(long_scene, tmp_path, 15)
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
    assert 15 <= n < 240
    for suffix, got in frames.items():
        assert np.array_equal(got, np.arange(n)), suffix
    for cmd, suffix in ((["rrd", "verify"], ".rrd"), (["mcap", "check"], ".mcap")):
        done = subprocess.run([str(RERUN), *cmd, str(tmp_path / f"run{suffix}")], capture_output=True,
                              text=True, timeout=120)
        assert done.returncode == 0, done.stdout + done.stderr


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
