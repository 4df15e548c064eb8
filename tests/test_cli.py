"""The console program end to end: scene, frontend, track, and a one-line error for each bad input."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
import urllib.request

import cv2
import numpy as np
import pytest
from conftest import ROOT, run_cli

from recorders.readers import read_recording


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("scene")
    result = run_cli("scene", out, "--frames", "12", "--seed", "2")
    assert result.returncode == 0, result.stderr
    return out


def assert_one_line_error(result, *fragments):
    assert result.returncode != 0
    err = result.stderr.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert err.startswith("stickgait: error: ")
    for f in fragments:
        assert f in err, err


def test_scene_writes_frames_and_truth(scene_dir):
    assert len(list(scene_dir.glob("frame_*.png"))) == 12
    for name in ("background.png", "truth.csv", "events.csv", "scene.json"):
        assert (scene_dir / name).is_file()
    assert len(list((scene_dir / "masks").glob("*.png"))) == 12


def test_frontend_writes_products(scene_dir, tmp_path):
    result = run_cli("frontend", scene_dir, "--background", scene_dir / "background.png", "--out", tmp_path,
                     "--name", "s")
    assert result.returncode == 0, result.stderr
    for product in ("frame", "silhouette", "skeleton", "sigma", "potential"):
        files = sorted((tmp_path / "s_frontend" / product).glob("*.png"))
        assert len(files) == 12, product
    sil = cv2.imread(str(tmp_path / "s_frontend" / "silhouette" / "0003.png"), cv2.IMREAD_GRAYSCALE)
    mask = cv2.imread(str(scene_dir / "masks" / "mask_0003.png"), cv2.IMREAD_GRAYSCALE)
    assert ((sil > 0) & (mask > 0)).sum() / ((sil > 0) | (mask > 0)).sum() > 0.9


@pytest.mark.parametrize("command", ["frontend", "track"])
def test_missing_input(command, tmp_path):
    assert_one_line_error(run_cli(command, tmp_path / "nope.mp4"), "nope.mp4", "no such file")


def test_empty_folder(tmp_path):
    (tmp_path / "empty").mkdir()
    assert_one_line_error(run_cli("frontend", tmp_path / "empty"), "empty", "no images")


def test_not_a_video(tmp_path):
    fake = tmp_path / "clip.mp4"
    fake.write_bytes(b"\x00\x01 definitely not a video " * 50)
    assert_one_line_error(run_cli("track", fake), "clip.mp4", "not a readable video")


def test_background_of_another_size(scene_dir, tmp_path):
    small = tmp_path / "bg.png"
    cv2.imwrite(str(small), np.zeros((10, 10, 3), np.uint8))
    result = run_cli("frontend", scene_dir, "--background", small)
    assert_one_line_error(result, "bg.png", "background is 10x10")


def test_frames_of_mixed_sizes(tmp_path):
    folder = tmp_path / "mixed"
    folder.mkdir()
    cv2.imwrite(str(folder / "a1.png"), np.zeros((20, 30), np.uint8))
    cv2.imwrite(str(folder / "a2.png"), np.zeros((21, 30), np.uint8))
    result = run_cli("frontend", folder, "--background", folder / "a1.png", "--out", tmp_path)
    assert_one_line_error(result, "a2.png", "differs from the first frame")


def test_output_folder_not_writable(scene_dir, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("a file, not a folder")
    result = run_cli("frontend", scene_dir, "--out", blocker / "sub", "--max-frames", "1")
    assert_one_line_error(result, "file")


def test_bad_init_file(scene_dir, tmp_path):
    init = tmp_path / "init.json"
    init.write_text('{"nodes": [[1, 2]]}')
    assert_one_line_error(run_cli("track", scene_dir, "--init", init), "init.json", "11 finite")


def test_track_writes_the_poses_table(scene_dir, tmp_path):
    result = run_cli("track", scene_dir, "--background", scene_dir / "background.png", "--out", tmp_path,
                     "--name", "walk")
    assert result.returncode == 0, result.stderr
    from recorders.poses_csv import read_poses
    from tracker.figure import POSE_COLUMNS

    table = tmp_path / "walk.poses.csv"
    assert table.read_text().splitlines()[0].split(",") == list(POSE_COLUMNS)
    poses = read_poses(table)
    assert list(poses["frame"]) == list(range(12))
    assert set(poses["status"]) <= {"ok", "low_confidence", "lost"}
    truth = np.loadtxt(scene_dir / "truth.csv", delimiter=",", skiprows=1, usecols=(14, 15))  # x6, y6: hip
    ok = poses["status"] == "ok"
    hip_error = np.hypot(poses["x6"][ok] - truth[ok, 0], poses["y6"][ok] - truth[ok, 1])
    # The first frames are still calibrating the person's height: hips within 3 % of it (4.5 px).
    assert ok.sum() >= 10 and np.median(hip_error) < 0.03 * 0.62 * 240


def test_track_writes_every_recording_and_inspect_reads_them(scene_dir, tmp_path):
    result = run_cli("track", scene_dir, "--out", tmp_path, "--name", "rec")
    assert result.returncode == 0, result.stderr
    for suffix in (".rrd", ".mcap", ".poses.csv"):
        shown = run_cli("inspect", tmp_path / f"rec{suffix}")
        assert shown.returncode == 0, shown.stderr
        assert "12 frames" in shown.stdout and "complete: yes" in shown.stdout
        if suffix != ".poses.csv":
            assert "/video/frame" in shown.stdout and "/angles/" in shown.stdout
    only_csv = run_cli("track", scene_dir, "--out", tmp_path / "csv", "--no-rrd", "--no-mcap")
    assert only_csv.returncode == 0, only_csv.stderr
    assert [p.name for p in (tmp_path / "csv").iterdir()] == [f"{scene_dir.name}.poses.csv"]


@pytest.mark.parametrize("name, content", [("junk.mcap", b"\x89MCAP0\r\n" + b"x" * 100),
                                           ("junk.rrd", b"garbage"), ("notes.txt", b"hello")])
def test_inspect_refuses_what_is_not_a_recording(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content)
    assert_one_line_error(run_cli("inspect", path), name)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_cli(*args: str) -> subprocess.Popen:
    """Start the console program in the background."""
    return subprocess.Popen([sys.executable, "-m", "stickgait", *map(str, args)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_http(port: int, proc: subprocess.Popen, timeout: float = 60) -> int | None:
    """HTTP status of http://127.0.0.1:port/ once it answers (None if it never does, or proc ends)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            return urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2).status
        except OSError:
            time.sleep(0.3)
    return None


def test_view_serves_a_recording_on_localhost(scene_dir, tmp_path):
    tracked = run_cli("track", scene_dir, "--out", tmp_path, "--name", "v", "--no-mcap", "--no-csv")
    assert tracked.returncode == 0, tracked.stderr
    web, grpc = free_port(), free_port()
    proc = start_cli("view", tmp_path / "v.rrd", "--web-port", web, "--grpc-port", grpc)
    try:
        assert wait_for_http(web, proc) == 200
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=30)
    # the printed address tells the page where the data is (without it the page shows a welcome screen)
    assert f"http://127.0.0.1:{web}/?url=rerun%2Bhttp://127.0.0.1:{grpc}/proxy" in out
    time.sleep(0.5)
    with pytest.raises(OSError):  # the viewer went down with stickgait
        urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=2)


def test_view_refuses_a_damaged_recording(tmp_path):
    bad = tmp_path / "bad.rrd"
    bad.write_bytes(b"not a recording")
    assert_one_line_error(run_cli("view", bad), "bad.rrd")


def test_track_serves_a_live_view(scene_dir, tmp_path):
    web = free_port()
    proc = start_cli("track", scene_dir, "--out", tmp_path, "--name", "live", "--serve", "--web-port", web,
                     "--grpc-port", free_port())
    table = tmp_path / "live.poses.csv"

    def rows() -> int:
        return len(table.read_text().splitlines()) - 1 if table.exists() else 0

    try:
        assert wait_for_http(web, proc) == 200
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and rows() < 12:
            time.sleep(0.3)
        assert proc.poll() is None  # done tracking, still serving
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    assert f"live view: http://127.0.0.1:{web}/?url=rerun%2Bhttp://127.0.0.1:" in out
    recorded, meta = read_recording(tmp_path / "live.rrd")
    assert list(recorded["frame"]) == list(range(12)) and meta["complete"]
