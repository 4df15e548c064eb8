"""Real footage: node errors on the Weizmann dog-walker clip against tests/data/dogwalker_truth.csv, and
end-to-end speed of `stickgait track` (both recorders on, one core) on that clip and on a rendered
720×1280 portrait video, which is tracked at its working resolution.

Usage: OMP_NUM_THREADS=1 python tools/real_clip.py [--clip DIR] [--frames N] [--skip-speed]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from recorders.poses_csv import read_poses
from tracker.annotated_truth import GROUPS, node_errors, read_truth
from tracker.scene import SceneParams, render_scene

ROOT = Path(__file__).resolve().parents[1]
CLIP = ROOT.parent / "shared" / "data" / "weizmann_dogwalker"
TRUTH = ROOT / "tests" / "data" / "dogwalker_truth.csv"


def track(input_path: Path, out: Path, *extra: str) -> tuple[float, Path]:
    """(seconds, poses.csv) of one `stickgait track` run with every recorder on."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "stickgait", "track", str(input_path), "--out", str(out),
                           "--name", "run", *extra], capture_output=True, text=True, cwd=ROOT)
    seconds = time.perf_counter() - t0
    if done.returncode != 0:
        sys.exit(f"stickgait track {input_path} failed:\n{done.stderr}")
    print("   ", done.stdout.splitlines()[0])
    return seconds, out / "run.poses.csv"


def poses_nodes(path: Path) -> tuple[dict[int, np.ndarray], np.ndarray]:
    """({frame: (11, 2) nodes in input pixels}, statuses) of a poses CSV."""
    p = read_poses(path)
    nodes = np.stack([np.stack([p[f"x{i}"], p[f"y{i}"]], axis=1) for i in range(11)], axis=1)
    return {int(f): n for f, n in zip(p["frame"], nodes, strict=True)}, p["status"]


def accuracy(clip: Path, out: Path) -> None:
    seconds, csv = track(clip, out, "--fps", "25")
    tracked, status = poses_nodes(csv)
    errors = node_errors(tracked, read_truth(TRUTH))
    n = len(status)
    print(f"dog-walker clip: {n} frames, {int((status == 'ok').sum())} ok, "
          f"{int((status == 'low_confidence').sum())} low_confidence, {int((status == 'lost').sum())} lost; "
          f"{seconds:.1f} s end to end = {n / seconds:.1f} fps (180x144, both recorders)")
    print(f"node errors against {len(errors.frames)} annotated frames (body height {errors.height:.0f} px; "
          f"legs labelled {'a=2, b=1' if errors.legs_swapped else 'a=1, b=2'} over the whole clip):")
    print("group   |  n | median px | p90 px | median / height")
    for g in GROUPS:
        e = errors.group(g)
        print(f"{g:7} | {len(e):2d} | {np.median(e):9.1f} | {np.percentile(e, 90):6.1f} | "
              f"{np.median(e) / errors.height:.3f}")


def portrait_speed(frames: int, out: Path) -> None:
    scene = render_scene(SceneParams(width=720, height=1280, n_frames=frames))
    video = out / "portrait.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), scene.params.fps, (720, 1280))
    for f in scene.frames:
        writer.write(f)
    writer.release()
    cv2.imwrite(str(out / "portrait_background.png"), scene.background)
    seconds, csv = track(video, out / "portrait", "--background", str(out / "portrait_background.png"))
    tracked, status = poses_nodes(csv)
    err = np.concatenate([np.linalg.norm(tracked[i] - scene.nodes[i], axis=1) for i in tracked])
    print(f"720x1280 rendered mp4, person {scene.params.body_px:.0f} px: {frames} frames in {seconds:.1f} s "
          f"end to end = {frames / seconds:.1f} fps (both recorders, working resolution); "
          f"{int((status == 'ok').sum())} ok; node median {np.nanmedian(err):.1f} px in input pixels")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--clip", type=Path, default=CLIP)
    ap.add_argument("--frames", type=int, default=60, help="frames of the rendered portrait video")
    ap.add_argument("--skip-speed", action="store_true", help="only the clip's accuracy")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        if args.clip.is_dir():
            accuracy(args.clip, Path(tmp) / "clip")
        else:
            print(f"{args.clip} is missing: no clip accuracy")
        if not args.skip_speed:
            portrait_speed(args.frames, Path(tmp))


if __name__ == "__main__":
    main()
