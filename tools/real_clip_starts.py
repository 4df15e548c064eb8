"""The dog-walker clip tracked from several start frames: one run of a 54-frame clip decides little (a
different first figure can change every later fit), so a setting is scored over the starts 0 … N−1,
against tests/data/dogwalker_truth.csv. By default the shanks' colour cost (appearance_cost) off and on;
with --set, the tracker those fields give.

Usage: OMP_NUM_THREADS=1 python tools/real_clip_starts.py [--clip DIR] [--starts N] [--no-leg-plausibility]
                                                          [--set NAME=VALUE …]
Prints per start and setting: the walking direction found, frames ok, knee flexion mean |tracked −
annotated| on the annotated frames, median knee and ankle errors (px), the legs whose gait report has a
plausible mean cycle (issue #6: knee flexion peak in swing 45–75°, hip range 30–55°) and the report's
cadence; then the means over the starts.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

from analysis.cycles import swing_peak_and_hip_range
from analysis.gait import analyse_table
from recorders.poses_csv import PosesCsv, read_poses
from tracker.annotated_truth import LEG_SWAP, node_errors, read_truth
from tracker.figure import angles_from_nodes, clinical_angles
from tracker.sources import estimate_background, open_source
from tracker.tracking import Tracker, TrackerParams

sys.path.insert(0, str(Path(__file__).resolve().parent))
from accuracy import overrides  # noqa: E402  (a sibling script)

ROOT = Path(__file__).resolve().parents[1]
CLIP = ROOT.parent / "shared" / "data" / "weizmann_dogwalker"
TRUTH = ROOT / "tests" / "data" / "dogwalker_truth.csv"
FPS = 25.0


def plausible_cycles(results: list) -> tuple[int, float]:
    """(legs whose report has a complete cycle with a plausible mean curve, the report's cadence), the
    report analysing the run's poses table as `stickgait report` does."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.poses.csv"
        with PosesCsv(path) as sink:
            for r in results:
                sink.write(r)
        gait = analyse_table(read_poses(path), {"fps": FPS})
    legs = 0
    for leg in "ab":
        peak, hip = swing_peak_and_hip_range(gait.cycles[leg], leg)
        legs += bool(45 <= peak <= 75 and 30 <= hip <= 55)
    return legs, gait.parameter("cadence").value


def score(frames: list[np.ndarray], background: np.ndarray, truth: dict, start: int,
          params: TrackerParams) -> tuple[int, float, float, float, float, int, float]:
    """(direction, ok fraction, knee flexion MAE °, knee median px, ankle median px, legs with a plausible
    cycle, cadence steps/min) of one run."""
    results = list(Tracker(background, FPS, params).run(frames[start:]))
    tracked = {r.index + start: r.nodes for r in results}
    truth = {f: n for f, n in truth.items() if f >= start}
    errors = node_errors(tracked, truth)
    shown = [f for f in sorted(truth) if np.isfinite(tracked[f]).all()]
    true = np.stack([truth[f] for f in shown])
    true = true[:, LEG_SWAP] if errors.legs_swapped else true
    knees = [clinical_angles(angles_from_nodes(n, 1))[:, [1, 3]]
             for n in (np.stack([tracked[f] for f in shown]), true)]
    direction = int(np.sign(sum(r.direction for r in results)))
    ok = sum(r.status == "ok" for r in results) / len(results)
    return (direction, ok, float(np.nanmean(np.abs(knees[0] - knees[1]))),
            float(np.median(errors.group("knees"))), float(np.median(errors.group("ankles"))),
            *plausible_cycles(results))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--clip", type=Path, default=CLIP)
    ap.add_argument("--starts", type=int, default=9)
    ap.add_argument("--no-leg-plausibility", action="store_true")
    ap.add_argument("--set", dest="params", action="append", default=[], metavar="NAME=VALUE",
                    help="track with these TrackerParams fields only, e.g. predictor=none")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    if not args.clip.is_dir():
        raise SystemExit(f"{args.clip} is missing: no clip to measure")
    source = open_source(args.clip, FPS)
    background = estimate_background(source)
    frames = [f for _, f in source]
    truth = read_truth(TRUTH)
    base = TrackerParams(leg_plausibility=not args.no_leg_plausibility)
    settings = {" ".join(args.params): dataclasses.replace(base, **overrides(args.params))} if args.params \
        else {f"colour cost {'on' if on else 'off'}": dataclasses.replace(base, appearance_cost=on)
              for on in (False, True)}
    print("setting | start | direction | ok | knee flexion MAE ° | knee median px | ankle median px | "
          "plausible legs | cadence")
    means = {}
    for name, params in settings.items():
        rows = []
        for start in range(args.starts):
            rows.append(score(frames, background, truth, start, params))
            d, ok, knee, kpx, apx, legs, cadence = rows[-1]
            print(f"{name} | {start:5d} | {d:+9d} | {ok:.2f} | {knee:18.1f} | {kpx:14.1f} | {apx:15.1f} | "
                  f"{legs:14d} | {cadence:7.0f}", flush=True)
        means[name] = np.array(rows)
    for name, r in means.items():
        right = int((r[:, 0] == 1).sum())
        ok, knee, kpx, apx = r[:, 1:5].mean(axis=0)
        both = int((r[:, 5] == 2).sum())
        print(f"{name}: walking direction right in {right} of {len(r)} starts; means: ok {ok:.3f}, "
              f"knee flexion MAE {knee:.1f}°, knee {kpx:.1f} px, ankle {apx:.1f} px; plausible cycles: "
              f"both legs in {both} of {len(r)} starts, {r[:, 5].sum():.0f} legs; cadence median "
              f"{np.nanmedian(r[:, 6]):.0f} steps/min")


if __name__ == "__main__":
    main()
