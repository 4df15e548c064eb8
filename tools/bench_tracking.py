"""Whole tracking speed (front end + head + DP + predictor) per frame at 256×240, on one core.

Usage: python tools/bench_tracking.py [--frames N] [--breakdown] [--repeat N]
Prints frames per second of the tracker on the bundled rendered scene, the front end's share, and
the speed ratio of the production DP to the pairwise reference on the tracker's own search areas.
--breakdown also prints where one more run's time goes (ms per frame, wall and CPU), per stage and
per kind of DP solve, with the caches as the runs before left them (warm). --repeat N also prints
the fastest of N more runs of the whole scene, caches warm (the first run builds the stick-geometry
and bilinear-weight caches a long video reuses).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections import defaultdict  # noqa: E402
from contextlib import contextmanager  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

import tracker.leg_separation as leg_separation_module  # noqa: E402
import tracker.start as start_module  # noqa: E402
import tracker.tracking as tracking_module  # noqa: E402
from tracker import dp  # noqa: E402
from tracker.frontend import FrontEnd  # noqa: E402
from tracker.head import HeadTracker  # noqa: E402
from tracker.predictor import AnglePredictor  # noqa: E402
from tracker.scene import SceneParams, render_scene  # noqa: E402
from tracker.tracking import FigureTracker, Tracker  # noqa: E402


def solve_kind(caller: str, areas) -> str:
    """Which of the tracker's solves this is, from the calling function and the search areas."""
    if caller == "_fit":
        return "DP coarse (whole figure)" if areas[1].step > 1 else "DP refine (1 px)"
    if caller == "_fit_legs":
        return "DP legs, joint" if areas[7].size > 1 else "DP legs, knees fixed"
    return f"DP {caller}"


@contextmanager
def timed(spent: dict, patches: list[tuple[object, str, str | None]]):
    """Wrap obj.name so that its wall and CPU time add to spent[label] (label None: a DP solve, by kind);
    an inner timed call is not counted again in its caller's stage."""
    saved, stack = [], []

    def wrap(fn, label):
        def inner(*args, **kwargs):
            key = label or solve_kind(sys._getframe(1).f_code.co_name, args[1])
            stack.append([0.0, 0.0])
            w0, c0 = time.perf_counter(), time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                w, c = time.perf_counter() - w0, time.process_time() - c0
                inner_w, inner_c = stack.pop()
                spent[key][0] += w - inner_w
                spent[key][1] += c - inner_c
                spent[key][2] += 1
                if stack:
                    stack[-1][0] += w
                    stack[-1][1] += c
        return inner

    for obj, name, label in patches:
        saved.append((obj, name, getattr(obj, name)))
        setattr(obj, name, wrap(getattr(obj, name), label))
    try:
        yield
    finally:
        for obj, name, fn in reversed(saved):
            setattr(obj, name, fn)


def breakdown(scene) -> None:
    """Time one more run stage by stage (the wrappers cost a little; the total is measured with them)."""
    spent: dict = defaultdict(lambda: [0.0, 0.0, 0])
    patches = [
        (FrontEnd, "process", "front end"),
        (HeadTracker, "locate", "head match"), (HeadTracker, "refresh", "head match"),
        (AnglePredictor, "update", "predictor"), (AnglePredictor, "predict", "predictor"),
        (tracking_module, "prior_costs", "prior costs"),
        (tracking_module, "solve", None), (tracking_module, "solve_subtrees", None),
        (start_module, "solve", None),
        (leg_separation_module, "solve", None),  # a lost leg searched again (DP refit_other_leg)
        (FigureTracker, "swapped_copy", "crossing forks (copies)"),
        (FigureTracker, "snapshot", "crossing forks (copies)"),
    ]
    with timed(spent, patches):
        w0, c0 = time.perf_counter(), time.process_time()
        n = len(list(Tracker(scene.background, scene.params.fps).run(scene.frames)))
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    spent["rest (tracker bookkeeping)"] = [wall - sum(v[0] for v in spent.values()),
                                          cpu - sum(v[1] for v in spent.values()), 0]
    print(f"\nbreakdown of one more run, caches warm ({n} frames; ms per frame, wall / CPU; calls/frame):")
    for key, (w, c, calls) in sorted(spent.items(), key=lambda kv: -kv[1][1]):
        share = c / cpu * 100
        print(f"  {key:28s} {w / n * 1e3:6.2f} / {c / n * 1e3:6.2f} ms  {share:4.1f}%  {calls / n:4.2f}")
    print(f"  {'total':28s} {wall / n * 1e3:6.2f} / {cpu / n * 1e3:6.2f} ms")


def cpu_time(work) -> float:
    """CPU seconds of one call of work()."""
    c0 = time.process_time()
    work()
    return time.process_time() - c0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--breakdown", action="store_true", help="also time every stage of a second run")
    ap.add_argument("--repeat", type=int, default=0,
                    help="also track the scene this many more times and print the fastest (warm caches: "
                         "a long video's steady state; the first run builds every cache)")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    scene = render_scene(SceneParams(n_frames=args.frames))
    calls = []
    solve = dp.solve

    def counting(potential, areas, cons, **k):
        calls.append(((potential, list(areas), cons), {n: list(v) if isinstance(v, list) else v
                                                        for n, v in k.items()}))
        return solve(potential, areas, cons, **k)

    legs_solves = []  # solve_subtrees: the legs below a fitted hip
    solve_subtrees = dp.solve_subtrees

    def counting_subtrees(*a, **k):
        legs_solves.append(1)
        return solve_subtrees(*a, **k)

    tracking_module.solve = counting
    tracking_module.solve_subtrees = counting_subtrees
    steps = []  # one per frame tracked by one hypothesis (the direction trial and crossing forks add some)
    track = FigureTracker._track

    def counting_steps(self, *a, **k):
        steps.append(1)
        return track(self, *a, **k)

    FigureTracker._track = counting_steps
    t0, c0 = time.perf_counter(), time.process_time()
    results = list(Tracker(scene.background, scene.params.fps).run(scene.frames))
    total, total_cpu = time.perf_counter() - t0, time.process_time() - c0
    tracking_module.solve = solve
    tracking_module.solve_subtrees = solve_subtrees
    FigureTracker._track = track
    front = FrontEnd(scene.background)
    t0 = time.perf_counter()
    for f in scene.frames:
        front.process(f)
    front_s = time.perf_counter() - t0
    n = len(results)
    print(f"{n} frames {scene.background.shape[1]}x{scene.background.shape[0]}, one core")
    print(f"whole tracking: {total / n * 1e3:6.1f} ms/frame {n / total:6.1f} fps "
          f"(CPU {total_cpu / n * 1e3:.1f} ms/frame; {len(steps) / n:.2f} tracker steps and "
          f"{(len(calls) + len(legs_solves)) / n:.1f} DP solves per frame)")
    print(f"   of which front end: {front_s / n * 1e3:6.1f} ms/frame")
    if args.repeat > 0:
        best = min(cpu_time(lambda: list(Tracker(scene.background, scene.params.fps).run(scene.frames)))
                   for _ in range(args.repeat))
        print(f"fastest of {args.repeat} more runs: {best / n * 1e3:6.1f} ms/frame CPU {n / best:6.1f} fps")
    if args.breakdown:  # before the solve below empties the caches: the steady state, as --repeat's
        breakdown(scene)
    # The run's largest solve (the coarse whole-figure search): its areas, constraints and priors.
    a, k = max(calls, key=lambda c: sum(area.size for area in c[0][1]))
    k.pop("stick_cache", None)  # the run's tables: timing the solve, not a cache hit
    dp.clear_caches()
    t0 = time.perf_counter()
    fast = solve(*a, **k)
    fast_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    slow = solve(*a, **{**k, "method": "pairwise"})
    slow_s = time.perf_counter() - t0
    sizes = [area.size for area in a[1]]
    same = bool(np.array_equal(fast.index, slow.index))
    print(f"DP on the run's largest solve (area sizes {sizes}): fast {fast_s * 1e3:.1f} ms, "
          f"pairwise {slow_s * 1e3:.0f} ms, ratio {slow_s / fast_s:.0f}x, same figure: {same}")


if __name__ == "__main__":
    main()
