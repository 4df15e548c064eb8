"""Gait events and parameters from kinematics against rendered scenes' exact truth.

Usage: python tools/events_accuracy.py [--frames N] [--quick] [--contact-tol H] | --bench N | --mocap [CSV]
Per scene variant (treadmill and overground, both directions, 30 fps, two cadences/seeds), twice:
on the TRUE trajectories (truth.csv as a poses table: the detector's own error) and on the TRACKED
run, written as a .poses.csv by the recorder and read back as a user would (tracking + detector).
Prints: events found / true, median |timing error| of heel strikes and toe offs in frames and their
signed median (the detector's bias against the scene's physical events: heel reaches / toe leaves the
ground), F1 of events matched within ±2 frames, the same for heel strikes referred to the embedded
motion's own heel strike (gait phase 0, itself a Zeni event of the mocap trial the motion came
from: Zeni's maxima hit it, the detector's contact-timed strikes come ~6.6 % of the stride, 2-2.5
frames, before it), and the cadence, stance % and stride length errors (stance against the physical
events).
Events within 3 frames of either end are not expected (an extremum needs samples on both sides).
Tracked leg labels are arbitrary (a silhouette does not say which leg is nearer): the labelling that
matches the truth better is used, as tracker.evaluation does.
--bench N only times analyse_table on an N-frame walk's exact trajectories (no tracking).
--mocap [CSV] checks the detector on the real marker trial (../shared/data/gait_mocap, 50 Hz) instead:
its physical events come from the foot markers (toe off: the TOE marker rises CONTACT_TOL body heights
above its stance level; heel strike: the heel reaches that height above its flat-foot level, the heel
being the foot's pivot in loading response: the instantaneous centre of rotation of the ANK–TOE segment
where it lies at the floor, per leg), the detector sees only hip and ankle joint centres resampled to
30 fps (and 50 fps), as a video would give them. It prints Zeni's lag and the interval from the
ankle's descent end to heel contact (analysis/events.py CONTACT_AFTER_DESCENT is its mean).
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

from analysis import events as events_mod
from analysis.gait import GaitAnalysis, analyse, analyse_table
from analysis.lowpass import design, filtfilt_segments
from analysis.options import AnalysisOptions
from analysis.scene_truth import true_parameters, truth_table
from recorders.poses_recorder import PosesRecorder
from tracker import figure
from tracker import scene as scene_mod
from tracker.evaluation import track_scene
from tracker.scene import Scene, SceneParams, render_scene

TOLERANCE = 2  # frames, for F1
EDGE = 3  # frames at either end where no event is expected
MOCAP_CSV = Path(__file__).resolve().parents[2] / "shared/data/gait_mocap/gait-pig_sagittal.csv"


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


# ---------------------------------------------------------------- the real marker trial

def load_mocap(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Times (s) and columns by name of the sagittal marker CSV (NaN where a marker was not seen)."""
    data = np.genfromtxt(path, delimiter=",", names=True)
    return data["time_s"], {name: data[name] for name in data.dtype.names}


def crossings(t: np.ndarray, y: np.ndarray, level: float, rising: bool) -> np.ndarray:
    """Times where y crosses level upward (rising) or downward, linearly interpolated."""
    a, b = y[:-1], y[1:]
    hit = (a <= level) & (b > level) if rising else (a > level) & (b <= level)
    i = np.flatnonzero(hit & np.isfinite(a) & np.isfinite(b))
    return t[i] + (t[i + 1] - t[i]) * (a[i] - level) / (a[i] - b[i])


def heel_pivot(ank: np.ndarray, toe: np.ndarray, floor_band: float) -> np.ndarray:
    """(along, up) of the heel in the foot frame (origin ANK marker, along = ANK→TOE): the median
    instantaneous centre of rotation of the foot segment over 2-sample steps of the loading response
    (foot rotating toe-down by > 2° while the toe is still up, the centre within floor_band of z = 0)."""
    u = (toe - ank) / np.linalg.norm(toe - ank, axis=1, keepdims=True)
    n = np.stack([-u[:, 1], u[:, 0]], axis=1)
    theta = np.arctan2(u[:, 1], u[:, 0])
    toe_stance = np.nanpercentile(toe[:, 1], 5)
    found = []
    for i in range(len(ank) - 2):
        j, k = i + 2, i + 1
        dth = theta[j] - theta[i]
        if not np.isfinite(dth) or dth > -np.radians(2) or not toe[k, 1] > toe_stance + floor_band / 4:
            continue
        rot = np.array([[np.cos(dth), -np.sin(dth)], [np.sin(dth), np.cos(dth)]])
        centre = np.linalg.solve(np.eye(2) - rot, ank[j] - rot @ ank[i])
        if abs(centre[1]) < floor_band:
            found.append([(centre - ank[k]) @ u[k], (centre - ank[k]) @ n[k]])
    return np.median(np.array(found), axis=0)


def mocap_events(t: np.ndarray, c: dict[str, np.ndarray], side: str, tol: float,
                 heel_shift: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Physical heel contacts and toe offs (s) of one leg from its ANK and TOE markers; heel_shift (mm)
    moves the heel pivot along the foot, to see how much the heel's contact depends on it."""
    ank = np.stack([c[f"{side}_ANK_marker_x_mm"], c[f"{side}_ANK_marker_z_mm"]], axis=1)
    toe = np.stack([c[f"{side}_TOE_marker_x_mm"], c[f"{side}_TOE_marker_z_mm"]], axis=1)
    along, up = heel_pivot(ank, toe, 30.0) + [heel_shift, 0.0]
    u = (toe - ank) / np.linalg.norm(toe - ank, axis=1, keepdims=True)
    heel = ank[:, 1] + along * u[:, 1] + up * u[:, 0]
    flat = ank[:, 1] < np.nanmin(ank[:, 1]) + tol  # foot flat: the ankle marker at its lowest
    heel = heel - np.nanmedian(heel[flat])
    toe_h = toe[:, 1] - np.nanmedian(toe[flat, 1])
    return crossings(t, heel, tol, rising=False), crossings(t, toe_h, tol, rising=True)


def mocap_nodes(t: np.ndarray, c: dict[str, np.ndarray], fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Frame times and (n, 11, 2) image-like nodes (mid-hip, left ankle = leg a, right = leg b; x forward,
    y down) resampled to fps over the stretch where all are seen, low-passed like the analysis does."""
    cols = {6: ("L_hip", "R_hip"), 9: ("L_ankle",), 10: ("R_ankle",)}
    seen = np.all([np.isfinite(c[f"{m}_{a}_mm"]) for ms in cols.values() for m in ms for a in "xz"], axis=0)
    a, b = np.flatnonzero(seen)[[0, -1]]
    times = np.arange(t[a], t[b] + 1e-9, 1.0 / fps)
    nodes = np.zeros((len(times), 11, 2))
    for node, markers in cols.items():
        for axis, sign in ((0, 1.0), (1, -1.0)):
            ys = np.mean([c[f"{m}_{'xz'[axis]}_mm"][a: b + 1] for m in markers], axis=0)
            nodes[:, node, axis] = sign * np.interp(times, t[a: b + 1], ys)
    opt = AnalysisOptions()
    return times, filtfilt_segments(nodes, design(fps, opt.cutoff_hz, opt.filter_order))


def mocap_truth(t: np.ndarray, c: dict[str, np.ndarray]) -> tuple[float, float, dict[str, tuple]]:
    """Body height estimate (mm: leg length over the scene's proportion), the contact tolerance (mm,
    CONTACT_TOL of it, as the scenes) and per leg ("a" left, "b" right) the marker events."""
    thigh = np.hypot(c["R_hip_x_mm"] - c["R_knee_x_mm"], c["R_hip_z_mm"] - c["R_knee_z_mm"])
    shank = np.hypot(c["R_knee_x_mm"] - c["R_ankle_x_mm"], c["R_knee_z_mm"] - c["R_ankle_z_mm"])
    body = float(np.nanmedian(thigh + shank) / (scene_mod.SEG["thigh"] + scene_mod.SEG["shank"]))
    tol = scene_mod.CONTACT_TOL * body
    return body, tol, {leg: mocap_events(t, c, side, tol) for leg, side in (("a", "L"), ("b", "R"))}


def mocap_errors(t: np.ndarray, c: dict[str, np.ndarray], truth: dict[str, tuple], fps: float,
                 descent: bool) -> tuple[dict[str, list[float]], list[float], float]:
    """Per kind, the detector's timing errors (s) against the marker events on the trial resampled to
    fps (descent=False: Zeni's heel strikes); the intervals from the ankle's descent end to each heel
    contact (fractions of the stride); the stride time (s)."""
    times, nodes = mocap_nodes(t, c, fps)
    stride = float(np.nanmean([events_mod.dominant_period(events_mod.leg_signal(nodes, leg, 1))
                               for leg in "ab"])) / fps
    errors: dict[str, list[float]] = {"heel_strike": [], "toe_off": []}
    gaps = []
    for e in events_mod.detect(nodes, np.arange(len(times)), fps, 1, descent=descent):
        marks = truth[e.leg][0 if e.kind == "heel_strike" else 1]
        when = times[0] + e.time_s
        if len(marks) and abs(err := when - marks[np.argmin(np.abs(marks - when))]) < 0.3 * stride:
            errors[e.kind].append(float(err))
            end = events_mod.descent_end(-nodes[:, 9 if e.leg == "a" else 10, 1], e.frame, stride * fps)
            if e.kind == "heel_strike" and not descent and end is not None:
                gaps.append(float((when - err - times[0] - end / fps) / stride))
    return errors, gaps, stride


def mocap_check(path: Path) -> int:
    """Print the detector's heel-strike / toe-off errors on the marker trial against its foot markers."""
    if not path.exists():
        print(f"{path}: not found (the shared mocap data is needed for --mocap)")
        return 2
    t, c = load_mocap(path)
    body, tol, truth = mocap_truth(t, c)
    print(f"mocap {path.name}: body height ≈ {body:.0f} mm (leg length / the scene's proportion), "
          f"contact tolerance {tol:.1f} mm")
    for leg, side in (("a", "L"), ("b", "R")):
        hs, to = truth[leg]
        shifted = [mocap_events(t, c, side, tol, s)[0] for s in (-10.0, 10.0)]
        print(f"  {side}: heel contacts {np.round(hs, 3)} s (heel pivot 10 mm back / forward: "
              f"{np.round(shifted[0], 3)} / {np.round(shifted[1], 3)}), toe offs {np.round(to, 3)} s")
    for fps in (30.0, 50.0):
        for name, descent in (("Zeni", False), ("detector", True)):
            errors, gaps, stride = mocap_errors(t, c, truth, fps, descent)
            for kind, err in errors.items():
                med = float(np.median(err))
                print(f"  {fps:g} fps {name:8s} {kind:11s}: error {np.round(np.array(err) * 1e3, 0)} ms, "
                      f"median {med * 1e3:+.0f} ms = {100 * med / stride:+.1f} % of the stride = "
                      f"{med * 30:+.2f} frames at 30 fps (n={len(err)})")
            if gaps:
                print(f"  {fps:g} fps descent end → heel contact: {np.round(100 * np.array(gaps), 2)} % of "
                      f"the stride, mean {100 * np.mean(gaps):.2f} % (CONTACT_AFTER_DESCENT = "
                      f"{100 * events_mod.CONTACT_AFTER_DESCENT:.1f} %)")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=150, help="frames per scene (30 fps)")
    ap.add_argument("--quick", action="store_true", help="one cadence per mode and direction")
    ap.add_argument("--bench", type=int, metavar="N", help="only time the analysis of an N-frame walk")
    ap.add_argument("--mocap", nargs="?", type=Path, const=MOCAP_CSV, metavar="CSV",
                    help="check the detector on the real marker trial instead (default the shared one)")
    ap.add_argument("--contact-tol", type=float, metavar="H",
                    help=f"height (× body height) under which the scene counts a foot as on the ground, "
                         f"for its true events (default the scene's {scene_mod.CONTACT_TOL})")
    args = ap.parse_args(argv)
    if args.contact_tol is not None:
        scene_mod.CONTACT_TOL = args.contact_tol  # read by scene.gait_events at render time
    if args.bench:
        bench(args.bench)
        return 0
    if args.mocap:
        return mocap_check(args.mocap)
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
