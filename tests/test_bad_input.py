"""Bad input through the real console program: each case is one line on stderr naming the file and the
problem, a non-zero exit, no traceback; a damaged video keeps the frames before the damage (exit 3).

The cases test_cli.py already covers (a missing input for track/frontend, an empty folder for frontend,
a junk .mp4, a background of another size, frames of mixed sizes for frontend, an --out below a file
for frontend, a bad init file, junk recordings for inspect and view) are not repeated here.
"""

from __future__ import annotations

import struct

import cv2
import numpy as np
import pytest
from conftest import run_cli

from recorders.readers import read_recording
from tracker.figure import POSE_COLUMNS
from tracker.scene import SceneParams, render_scene

FRAMES, FPS = 20, 30.0
DAMAGED_INPUT = 3  # stickgait's exit status for a damaged video whose first frames were still tracked


def assert_one_line_error(result, *fragments):
    assert result.returncode == 2, (result.returncode, result.stderr)
    err = result.stderr.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert err.startswith("stickgait: error: ")
    for f in fragments:
        assert str(f) in err, err


def warnings_of(result) -> list[str]:
    """The stderr lines, each of which must be a one-line stickgait warning."""
    lines = result.stderr.strip().splitlines()
    assert "Traceback" not in result.stderr
    assert all(line.startswith("stickgait: warning: ") for line in lines), result.stderr
    return lines


def write_avi(path, frames) -> None:
    """Frames as an MJPG .avi (each frame a JPEG in its own chunk)."""
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (w, h))
    for f in frames:
        writer.write(f)
    writer.release()


def avi_frames_before(data: bytes, cut: int) -> tuple[int, int, bool]:
    """(frames in the file, frames whose whole chunk lies before byte `cut`, whether the cut falls inside
    a frame's chunk), from the AVI's own structure: the chunks of its 'movi' list."""
    pos, total, whole, inside = data.index(b"movi") + 4, 0, 0, False
    while pos + 8 <= len(data) and data[pos:pos + 4] != b"idx1":
        size = struct.unpack("<I", data[pos + 4:pos + 8])[0]
        if data[pos + 2:pos + 4] in (b"dc", b"db"):
            total += 1
            whole += pos + 8 + size <= cut
            inside |= pos < cut < pos + 8 + size
        pos += 8 + size + (size & 1)
    return total, whole, inside


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    """A short rendered walk as an MJPG .avi, its background, and the run's three recordings."""
    root = tmp_path_factory.mktemp("walk")
    scene = render_scene(SceneParams(width=128, height=120, n_frames=FRAMES, seed=1))
    write_avi(root / "walk.avi", scene.frames)
    cv2.imwrite(str(root / "background.png"), scene.background)
    result = run_cli("track", root / "walk.avi", "--background", root / "background.png", "--out", root)
    assert result.returncode == 0, result.stderr
    return root, scene


# ---------------------------------------------------------------- missing files

@pytest.mark.parametrize("case", ["background", "init", "inspect", "view", "report"])
def test_missing_file(walk, tmp_path, case):
    root, _ = walk
    missing = tmp_path / {"background": "empty.png", "init": "init.json", "inspect": "run.mcap",
                          "view": "run.rrd", "report": "run.poses.csv"}[case]
    if case in ("background", "init"):
        result = run_cli("track", root / "walk.avi", f"--{case}", missing, "--out", tmp_path)
    else:
        result = run_cli(case, missing)
    assert_one_line_error(result, missing, "no such")


# ---------------------------------------------------------------- inputs that are not frames

def test_folder_with_no_frames(tmp_path):
    folder = tmp_path / "frames"
    folder.mkdir()
    (folder / "notes.txt").write_text("no frames here")
    cv2.imwrite(str(folder / "background.png"), np.zeros((8, 8), np.uint8))  # a background is no frame
    assert_one_line_error(run_cli("track", folder, "--out", tmp_path), folder, "holds no images")


@pytest.mark.parametrize("name, content, problem", [
    ("empty.avi", b"", "the file is empty"),
    ("header.mp4", b"\x00\x00\x00\x18ftypisom" + bytes(12), "its index, the moov atom, is missing"),
])
def test_not_a_video(tmp_path, name, content, problem):
    path = tmp_path / name
    path.write_bytes(content)
    assert_one_line_error(run_cli("track", path, "--out", tmp_path), path, problem)


def test_an_image_is_not_a_video(walk, tmp_path):
    root, _ = walk
    image = root / "background.png"
    assert_one_line_error(run_cli("track", image, "--out", tmp_path), image, "single image")


def test_mp4_cut_short_names_its_missing_index(walk, tmp_path):
    """OpenCV writes the MP4 index (moov) last: cut at 60 %, no frame of it can be found."""
    _, scene = walk
    full, cut = tmp_path / "full.mp4", tmp_path / "cut.mp4"
    writer = cv2.VideoWriter(str(full), cv2.VideoWriter_fourcc(*"mp4v"), FPS, (128, 120))
    for f in scene.frames:
        writer.write(f)
    writer.release()
    data = full.read_bytes()
    assert b"moov" in data[len(data) * 6 // 10:]  # the index is in the part cut off
    cut.write_bytes(data[:len(data) * 6 // 10])
    assert_one_line_error(run_cli("track", cut, "--out", tmp_path), cut, "moov atom, is missing")


# ---------------------------------------------------------------- a truncated video

@pytest.mark.parametrize("command", ["track", "frontend"])
def test_truncated_video_keeps_the_frames_before_the_damage(walk, tmp_path, command):
    root, _ = walk
    data = (root / "walk.avi").read_bytes()
    cut_at = len(data) * 6 // 10
    total, whole, inside = avi_frames_before(data, cut_at)
    assert total == FRAMES and inside and 0 < whole < FRAMES
    cut = tmp_path / "cut.avi"
    cut.write_bytes(data[:cut_at])
    result = run_cli(command, cut, "--background", root / "background.png", "--out", tmp_path)
    assert result.returncode == DAMAGED_INPUT, result.stderr
    [warning] = warnings_of(result)
    assert str(cut) in warning and f"of the {FRAMES} it announces" in warning
    assert f"the {whole} frames before the damage were processed and kept" in warning
    if command == "frontend":
        assert len(list((tmp_path / "cut_frontend" / "silhouette").glob("*.png"))) == whole
        return
    assert result.stdout.startswith(f"{whole} frames (")
    for suffix in (".mcap", ".rrd", ".poses.csv"):
        table, meta = read_recording(tmp_path / f"cut{suffix}")
        assert list(table["frame"]) == list(range(whole)) and meta["complete"], suffix
        np.testing.assert_allclose(table["time_s"], np.arange(whole) / FPS, atol=1e-6)


# ---------------------------------------------------------------- frames and backgrounds that do not fit

def test_track_refuses_frames_of_mixed_sizes(walk, tmp_path):
    _, scene = walk
    folder = tmp_path / "mixed"
    folder.mkdir()
    for i, frame in enumerate(scene.frames[:4]):
        cv2.imwrite(str(folder / f"f{i}.png"), frame if i != 2 else frame[:-2])
    assert_one_line_error(run_cli("track", folder, "--out", tmp_path), folder / "f2.png",
                          "frame size 128x118 differs from the first frame's 128x120")


def test_track_refuses_gray_frames_among_colour_ones(walk, tmp_path):
    """Same size, but one frame gray: the median background of the frames could not be formed."""
    _, scene = walk
    folder = tmp_path / "mixed"
    folder.mkdir()
    for i, frame in enumerate(scene.frames[:4]):
        cv2.imwrite(str(folder / f"f{i}.png"), frame if i != 3 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY))
    assert_one_line_error(run_cli("track", folder, "--out", tmp_path), folder / "f3.png",
                          "frame is gray but the first frame is colour")


def test_background_that_is_not_an_image(walk, tmp_path):
    root, _ = walk
    fake = tmp_path / "background.png"
    fake.write_text("not an image")
    assert_one_line_error(run_cli("track", root / "walk.avi", "--background", fake, "--out", tmp_path),
                          fake, "not a readable image")


@pytest.mark.parametrize("option, value, problem", [("--fps", "inf", "frame rate must be between"),
                                                    ("--max-frames", "0", "--max-frames must be at least 1")])
def test_option_values_out_of_range(walk, tmp_path, option, value, problem):
    root, _ = walk
    result = run_cli("track", root / "walk.avi", option, value, "--out", tmp_path)
    assert_one_line_error(result, problem)


# ---------------------------------------------------------------- an output folder that cannot be written

@pytest.mark.parametrize("command", ["track", "report"])
def test_output_folder_below_a_file(walk, tmp_path, command):
    root, _ = walk
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    if command == "track":
        result = run_cli("track", root / "walk.avi", "--out", blocker / "out", "--max-frames", "2")
    else:
        result = run_cli("report", root / "walk.poses.csv", "--out", blocker / "report.html", "--no-rrd")
    assert_one_line_error(result, blocker, "cannot create the output folder")
    assert blocker.read_text() == "not a folder"


def test_output_folder_that_is_a_file(walk, tmp_path):
    root, _ = walk
    blocker = tmp_path / "out"
    blocker.write_text("not a folder")
    result = run_cli("track", root / "walk.avi", "--out", blocker, "--max-frames", "2")
    assert_one_line_error(result, blocker, "cannot create the output folder")


# ---------------------------------------------------------------- damaged recordings

def cut_poses(root, tmp_path):
    """The run's poses table cut in the middle of a row: (path, complete rows before the cut)."""
    text = (root / "walk.poses.csv").read_bytes()
    cut_at = len(text) * 6 // 10
    assert text[cut_at - 1:cut_at] != b"\n"
    path = tmp_path / "cut.poses.csv"
    path.write_bytes(text[:cut_at])
    return path, text[:cut_at].count(b"\n") - 1  # lines ended, less the header


def test_inspect_recovers_the_whole_rows_of_a_cut_poses_table(walk, tmp_path):
    root, _ = walk
    path, rows = cut_poses(root, tmp_path)
    result = run_cli("inspect", path)
    assert result.returncode == 0 and not result.stderr, result.stderr
    assert f"{rows} frames" in result.stdout and "complete: no" in result.stdout
    with pytest.warns(UserWarning, match=f"recovered {rows} frames"):
        table, meta = read_recording(path)
    whole, _ = read_recording(root / "walk.poses.csv")
    assert not meta["complete"] and list(table) == list(POSE_COLUMNS)
    for column in POSE_COLUMNS:
        if column == "status":
            assert list(table[column]) == list(whole[column][:rows])
        else:
            np.testing.assert_array_equal(table[column], whole[column][:rows])


def test_poses_table_with_a_damaged_row(walk, tmp_path):
    root, _ = walk
    lines = (root / "walk.poses.csv").read_text().splitlines(keepends=True)
    lines[5] = lines[5].replace(",", ";", 3)
    path = tmp_path / "bad.poses.csv"
    path.write_text("".join(lines))
    assert_one_line_error(run_cli("inspect", path), path, "damaged poses table: line 6")


def flipped(src, dst, at: float = 0.5, count: int = 64):
    """A copy of src with `count` bytes inverted from `at` (fraction of its size) on."""
    data = bytearray(src.read_bytes())
    start = int(len(data) * at)
    for i in range(start, start + count):
        data[i] ^= 0xFF
    dst.write_bytes(bytes(data))
    return dst


@pytest.mark.parametrize("command", ["inspect", "view", "report"])
def test_mcap_with_flipped_bytes(walk, tmp_path, command):
    """The middle of the file is an image chunk: its CRC no longer matches."""
    root, _ = walk
    bad = flipped(root / "walk.mcap", tmp_path / "bad.mcap")
    assert_one_line_error(run_cli(command, bad, timeout=120), bad, "damaged")


def test_rrd_whose_header_is_damaged(walk, tmp_path):
    root, _ = walk
    bad = flipped(root / "walk.rrd", tmp_path / "bad.rrd", at=0.0, count=4)
    assert_one_line_error(run_cli("inspect", bad), bad, 'expected FourCC header "RRF2"')


def test_rrd_with_flipped_bytes_is_read_or_refused_in_one_line(walk, tmp_path):
    """Rerun's .rrd has no checksums: damage inside an image chunk leaves the table readable, damage
    in the table's chunks cannot be read; either way, no traceback and no crash (test_fuzz tries more)."""
    root, _ = walk
    bad = flipped(root / "walk.rrd", tmp_path / "bad.rrd")
    result = run_cli("inspect", bad, timeout=120)
    if result.returncode == 2:
        assert_one_line_error(result, bad)
    else:
        assert result.returncode == 0, (result.returncode, result.stderr[-3000:])
        warnings_of(result)


def test_report_on_a_cut_poses_table_says_it_is_incomplete(walk, tmp_path):
    root, _ = walk
    path, rows = cut_poses(root, tmp_path)
    result = run_cli("report", path, "--out", tmp_path / "r" / "cut.html", "--no-rrd")
    assert result.returncode == 0, result.stderr
    [warning] = warnings_of(result)
    assert str(path) in warning and f"recovered {rows} frames" in warning
    assert result.stdout.startswith(f"gait report of {path}: {rows} frames")


def test_view_refuses_a_poses_table(walk):
    root, _ = walk
    assert_one_line_error(run_cli("view", root / "walk.poses.csv"), "walk.poses.csv", "opens .rrd and .mcap")


# ---------------------------------------------------------------- a video with no person

def test_a_video_with_no_person(walk, tmp_path):
    """The background alone, repeated: every frame lost, a warning that says so, and a report that says
    there is no person rather than failing."""
    _, scene = walk
    empty = tmp_path / "empty.avi"
    write_avi(empty, [scene.background] * 12)
    result = run_cli("track", empty, "--out", tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("12 frames (0 ok, 0 low_confidence, 12 lost)")
    [warning] = warnings_of(result)
    assert str(empty) in warning and "no person found: all 12 frames are lost" in warning
    table, _ = read_recording(tmp_path / "empty.mcap")
    assert set(table["status"]) == {"lost"} and len(table["status"]) == 12
    report = run_cli("report", tmp_path / "empty.mcap", "--out", tmp_path / "report" / "empty.html")
    assert report.returncode == 0, report.stderr
    [warning] = warnings_of(report)
    assert "no person found: all 12 frames are lost" in warning
    assert (tmp_path / "report" / "empty.html").is_file()
