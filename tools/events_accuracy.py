"""Gait events and parameters from kinematics against rendered scenes' exact truth.

Usage: python tools/events_accuracy.py [--frames N] [--quick] | [--bench N]
Per scene variant (treadmill and overground, both directions, 30 fps, two cadences/seeds), twice:
on the TRUE trajectories (truth.csv as a poses table: the detector's own error) and on the TRACKED
run, written as a .poses.csv by the recorder and read back as a user would (tracking + detector).
Prints: events found / true, median |timing error| of heel strikes and toe offs in frames and their
signed median (the detector's bias against the scene's physical events: heel reaches / toe leaves the
ground), F1 of events matched within ±2 frames, the same for heel strikes referred to the embedded
motion's own heel strike (gait phase 0, itself a Zeni event of the mocap trial the motion came
from), and the cadence, stance % and stride length errors (stance against the physical events).
Events within 3 frames of either end are not expected (an extremum needs samples on both sides).
Tracked leg labels are arbitrary (a silhouette does not say which leg is nearer): the labelling that
matches the truth better is used, as tracker.evaluation does.
--bench N only times analyse_table on an N-frame walk's exact trajectories (no tracking).
--contact-tol H re-defines the scene's physical events with another ground-contact tolerance (body
heights): the rendered feet approach and leave the floor within a pixel for several frames, so those
event times move by frames with it (a measure of how sharp the physical truth is).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from analysis.gait import GaitAnalysis, analyse, analyse_table
from analysis.scene_truth import true_parameters, truth_table
from recorders.poses_recorder import PosesRecorder
from tracker import figure
from tracker import scene as scene_mod
from tracker.evaluation import track_scene
from tracker.scene import Scene, SceneParams, render_scene

TOLERANCE = 2  # frames, for F1
EDGE = 3  # frames at either end where no event is expected


def variants(frames: int, quick: bool) -> dict[str, SceneParams]:
    """Treadmill / overground × both directions × (cadence, seed); overground frames are wide enough
    for the whole walk to stay in view."""
    out = {}
    for mode in ("treadmill", "overground"):
        for d in (1, -1):
            for cadence, seed in ((95.0, 0), (118.0, 1))[: 1 if quick else 2]:
                width = 256 if mode == "treadmill" else 640
                out[f"{mode} d={d:+d} {cadence:g}/min s{seed}"] = SceneParams(
                    width=width, n_frames=frames, mode=mode, direction=d, cadence=cadence, seed=seed)
    return out


Timed = tuple[str, str, float]  # leg, kind, time in frames


def match(true: list[Timed], found: list[Timed]) -> list[tuple[float, float]]:
    """Greedy one-to-one pairs (true time, found time) of the same leg and kind within the tolerance
    (times in frames), nearest first."""
    pairs = sorted(((abs(t[2] - f[2]), i, j) for i, t in enumerate(true) for j, f in enumerate(found)
                    if t[:2] == f[:2] and abs(t[2] - f[2]) <= TOLERANCE))
    used_t, used_f, out = set(), set(), []
    for _, i, j in pairs:
        if i not in used_t and j not in used_f:
            used_t.add(i)
            used_f.add(j)
            out.append((true[i][2], found[j][2]))
    return out


def score(scene: Scene, ga: GaitAnalysis, swap: bool) -> dict[str, float]:
    """Timing errors (frames), F1 and parameter errors of one analysis against the scene's truth."""
    fps, n = scene.params.fps, scene.params.n_frames
    other = {"a": "b", "b": "a"}
    true = [(leg, kind, t * fps) for leg, kind, _, t in scene.events]
    found = [(other[e.leg] if swap else e.leg, e.kind, e.time_s * fps) for e in ga.events]
    inside = [e for e in true if EDGE <= e[2] <= n - 1 - EDGE]
    found_inside = [e for e in found if EDGE <= e[2] <= n - 1 - EDGE]
    recall = len(match(inside, found)) / max(len(inside), 1)
    precision = len(match(true, found_inside)) / max(len(found_inside), 1)
    out = {"found": len(found_inside), "true": len(inside),
           "f1": 2 * precision * recall / (precision + recall) if precision + recall else 0.0}
    for kind in ("heel_strike", "toe_off"):
        err = [f - t for t, f in match([e for e in inside if e[1] == kind], found)]
        out[f"{kind} |err|"] = float(np.median(np.abs(err))) if err else float("nan")
        out[f"{kind} bias"] = float(np.median(err)) if err else float("nan")
    kin = [(leg, kind, t) for leg, kind, t in inside if kind == "toe_off"] + motion_strikes(scene)
    kin_inside = [e for e in kin if EDGE <= e[2] <= n - 1 - EDGE]
    r, p = len(match(kin_inside, found)) / max(len(kin_inside), 1), len(match(kin, found_inside)) / max(
        len(found_inside), 1)
    out["f1 motion HS"] = 2 * p * r / (p + r) if p + r else 0.0
    err = [f - t for t, f in match([e for e in kin_inside if e[1] == "heel_strike"], found)]
    out["HS |err| motion"] = float(np.median(np.abs(err))) if err else float("nan")
    truth = true_parameters(scene)
    out["cadence err"] = ga.parameter("cadence").value - truth["cadence"]
    out["stance err"] = ga.parameter("stance_pct").value - truth["stance_pct"]
    out["stride err %"] = 100 * (ga.parameter("stride_length_px").value / truth["stride_length_px"] - 1)
    out["cycles"] = ga.quality["cycles_used"]
    return out


def motion_strikes(scene: Scene) -> list[Timed]:
    """Heel strikes as the embedded motion defines them (gait phase 0 of each leg; tracker/gait_motion.py
    set phase 0 at the mocap subject's Zeni heel strike), in frames."""
    p, out = scene.params, []
    for leg, offset in (("a", 0.0), ("b", 0.5)):
        k = np.arange(np.floor(p.start_phase - offset) - 1, p.n_frames / (p.fps * p.stride_s) + 2)
        t = (k + offset - p.start_phase) * p.stride_s * p.fps
        out += [(leg, "heel_strike", float(x)) for x in t if 0 <= x <= p.n_frames - 1]
    return out


def tracked_analysis(scene: Scene, folder: Path, name: str) -> GaitAnalysis:
    """Track the scene, record it as a .poses.csv with the recorder and analyse the file."""
    path = folder / f"{name}.poses.csv"
    with PosesRecorder(path) as rec:
        for result in track_scene(scene):
            rec.write(result, None)
    return analyse(path)


COLUMNS = ("found", "true", "heel_strike |err|", "heel_strike bias", "toe_off |err|", "toe_off bias", "f1",
           "HS |err| motion", "f1 motion HS", "cadence err", "stance err", "stride err %", "cycles")


def row(name: str, source: str, s: dict[str, float]) -> str:
    def cell(c: str) -> str:
        if c in ("found", "true", "cycles"):
            return f"{s[c]:.0f}"
        return f"{s[c]:.2f}" if "|" in c or c.startswith("f1") else f"{s[c]:+.2f}"

    cells = [cell(c) for c in COLUMNS]
    return " | ".join([name.ljust(34), source.ljust(7), *(c.rjust(len(h)) for c, h in zip(cells, COLUMNS,
                                                                                            strict=True))])


def bench(frames: int) -> None:
    """Time analyse_table on the exact trajectories of a long treadmill walk (no images rendered)."""
    params = SceneParams(n_frames=frames)
    t = np.arange(frames) / params.fps
    pts, _ = scene_mod.image_points(params, t)
    table = scene_mod.pose_columns(scene_mod.node_array(pts), params.direction, params.fps)
    table.update(status=np.array(["ok"] * frames), energy=np.zeros(frames))
    t0 = time.perf_counter()
    ga = analyse_table({c: table[c] for c in figure.POSE_COLUMNS}, {"fps": params.fps})
    t1 = time.perf_counter()
    ga.to_dict()
    t2 = time.perf_counter()
    print(f"analyse_table: {frames} frames ({ga.quality['cycles_used']} cycles) in {t1 - t0:.2f} s "
          f"({1e3 * (t1 - t0) / frames:.3f} ms/frame); to_dict {t2 - t1:.2f} s")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=150, help="frames per scene (30 fps)")
    ap.add_argument("--quick", action="store_true", help="one cadence per mode and direction")
    ap.add_argument("--bench", type=int, metavar="N", help="only time the analysis of an N-frame walk")
    ap.add_argument("--contact-tol", type=float, metavar="H",
                    help=f"height (× body height) under which the scene counts a foot as on the ground, "
                         f"for its true events (default the scene's {scene_mod.CONTACT_TOL})")
    args = ap.parse_args(argv)
    if args.contact_tol is not None:
        scene_mod.CONTACT_TOL = args.contact_tol  # read by scene.gait_events at render time
    if args.bench:
        bench(args.bench)
        return 0
    print(" | ".join(["scene".ljust(34), "data".ljust(7), *COLUMNS]))
    totals: dict[str, list[dict[str, float]]] = {"truth": [], "tracked": []}
    with tempfile.TemporaryDirectory() as tmp:
        for k, (name, params) in enumerate(variants(args.frames, args.quick).items()):
            t0 = time.perf_counter()
            scene = render_scene(params)
            s = score(scene, analyse_table(truth_table(scene), {"fps": params.fps}), swap=False)
            totals["truth"].append(s)
            print(row(name, "truth", s))
            ga = tracked_analysis(scene, Path(tmp), f"v{k}")
            s = max((score(scene, ga, swap) for swap in (False, True)), key=lambda x: x["f1"])
            totals["tracked"].append(s)
            print(row(name, "tracked", s) + f"   ({time.perf_counter() - t0:.0f} s, "
                  f"{ga.quality['ok']}/{ga.quality['frames']} ok)")
            sys.stdout.flush()
    print("\nmedian over variants (timing errors in frames at 30 fps; targets on tracked: |err| ≤ 1, "
          "F1 ≥ 0.95)")
    for source, rows in totals.items():
        med = {c: float(np.nanmedian([r[c] for r in rows])) for c in COLUMNS}
        print(row("all variants", source, med))
    return 0


if __name__ == "__main__":
    sys.exit(main())
