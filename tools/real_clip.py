"""Real footage: node errors on the Weizmann dog-walker clip against tests/data/dogwalker_truth.csv, the
gait report's figures of issue #6 (complete cycles per leg, knee flexion peak in swing, hip range,
cadence), and end-to-end speed of `stickgait track` (both recorders on, one core) on that clip and on a
rendered 720×1280 portrait video, which is tracked at its working resolution.

Usage: OMP_NUM_THREADS=1 python tools/real_clip.py [--clip DIR] [--frames N] [--skip-speed]
       [--no-leg-plausibility]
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

from analysis.cycles import swing_peak_and_hip_range
from analysis.gait import analyse
from recorders.poses_csv import read_poses
from tracker.annotated_truth import GROUPS, LEG_SWAP, node_errors, read_truth
from tracker.figure import angles_from_nodes, clinical_angles
from tracker.scene import SceneParams, render_scene

ROOT = Path(__file__).resolve().parents[1]
CLIP = ROOT.parent / "shared" / "data" / "weizmann_dogwalker"
TRUTH = ROOT / "tests" / "data" / "dogwalker_truth.csv"


EXTRA: tuple[str, ...] = ()  # more `stickgait track` options (--no-leg-plausibility)


def track(input_path: Path, out: Path, *extra: str) -> tuple[float, Path]:
    """(seconds, poses.csv) of one `stickgait track` run with every recorder on."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "stickgait", "track", str(input_path), "--out", str(out),
                           "--name", "run", *EXTRA, *extra], capture_output=True, text=True, cwd=ROOT)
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


def report_figures(recording: Path) -> None:
    """The gait report's cycles per leg, mean knee flexion peak in swing (after the mean toe off), hip
    range of the mean cycle, and cadence, against the issue's ranges (knee peak 45–75°, hip 30–55°)."""
    gait = analyse(recording)
    for leg in "ab":
        c = gait.cycles[leg]
        line = f"leg {leg}: {c.n_used} complete cycles used ({c.n_excluded} excluded)"
        if c.n_used:
            peak, hip = swing_peak_and_hip_range(c, leg)
            line += f"; knee peak in swing {peak:.0f}° (45–75), hip range {hip:.0f}° (30–55)"
        print(line)
    cadence = gait.parameter("cadence")
    value = f"{cadence.value:.0f}" if np.isfinite(cadence.value) else "n/a"
    print(f"cadence {value} steps/min from {cadence.n} steps (the clip: about 105–115)")


def knee_flexion(tracked: dict[int, np.ndarray], truth: dict[int, np.ndarray], swapped: bool) -> None:
    """Knee flexion (°) tracked and annotated on every annotated frame, leg by leg (the annotation's legs
    1/2 as node_errors matched them to a/b), and the mean absolute difference: node errors alone do not
    show a knee bent where the annotated leg is straight."""
    frames = [f for f in sorted(truth) if f in tracked and np.isfinite(truth[f][[6, 7, 8, 9, 10]]).all()]
    true = np.stack([truth[f] for f in frames])
    if swapped:
        true = true[:, LEG_SWAP]
    fit = np.stack([tracked[f] for f in frames])
    k_true = clinical_angles(angles_from_nodes(true, 1))[:, [1, 3]]
    k_fit = clinical_angles(angles_from_nodes(fit, 1))[:, [1, 3]]
    print("knee flexion ° at the annotated frames, tracked / annotated (leg a | leg b):")
    print("  " + "  ".join(f"{f}: {a:.0f}/{b:.0f}|{c:.0f}/{d:.0f}"
                           for f, (a, c), (b, d) in zip(frames, k_fit, k_true, strict=True)))
    print(f"  knee flexion mean |tracked − annotated| {np.nanmean(np.abs(k_fit - k_true)):.1f}°, "
          f"frames with a knee bent > 30° more than annotated: {int((k_fit - k_true > 30).any(axis=1).sum())}"
          f" of {len(frames)}")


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
    knee_flexion(tracked, read_truth(TRUTH), errors.legs_swapped)
    report_figures(csv.parent / "run.mcap")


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
    ap.add_argument("--no-leg-plausibility", action="store_true",
                    help="track with `stickgait track --no-leg-plausibility` (shanks not kept to walking)")
    ap.add_argument("--track-args", default="", metavar="ARGS",
                    help="more `stickgait track` options, e.g. '--predictor adaptive' (one string)")
    args = ap.parse_args()
    global EXTRA
    EXTRA = (("--no-leg-plausibility",) if args.no_leg_plausibility else ()) + tuple(args.track_args.split())
    with tempfile.TemporaryDirectory() as tmp:
        if args.clip.is_dir():
            accuracy(args.clip, Path(tmp) / "clip")
        else:
            print(f"{args.clip} is missing: no clip accuracy")
        if not args.skip_speed:
            portrait_speed(args.frames, Path(tmp))


if __name__ == "__main__":
    main()
