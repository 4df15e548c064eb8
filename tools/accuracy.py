"""Tracking accuracy on rendered scenes driven by the real mocap motion, and the paper's two ablations.

Usage: python tools/accuracy.py [--frames N] [--seed S | --seeds S …] [--jobs J] [--no-ablations]
                                [--set NAME=VALUE …]
Prints one table per question and seed: the scene variants with the default tracker (or the one --set
gives, e.g. --set predictor=adaptive), then its ablations: the squared potential (Eq. 3.3 against 3.4)
and each other predictor (the paper's adaptive LMS, none: search around the last figure, fixed). Each
table ends with its summary against issue #3's targets: rows meeting them (hip and knee MAE ≤ 4° on the
clean, right-to-left and overground rows, ≤ 6° on the nuisance rows, no swaps), rows with the median
leg-node error ≤ 3 px, total swaps and the mean of the four MAEs; with several seeds, the same over all.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import cv2

from tracker.evaluation import ANGLES, HEADER, Accuracy, evaluate, track_scene
from tracker.scene import NUISANCES, SceneParams, all_nuisances, render_scene
from tracker.tracking import TrackerParams

CLEAN_ROWS = ("clean", "right-to-left", "overground")  # held to the clean target
CLEAN_MAE, NUISANCE_MAE, LEG_MEDIAN_PX = 4.0, 6.0, 3.0


def variants(base: SceneParams) -> dict[str, SceneParams]:
    """Scene variants: clean, each nuisance alone, all of them, the other direction, overground."""
    out = {"clean": base}
    out.update({n: dataclasses.replace(base, **{n: True}) for n in NUISANCES})
    out["all nuisances"] = all_nuisances(base)
    out["right-to-left"] = dataclasses.replace(base, direction=-1)
    out["overground"] = dataclasses.replace(base, mode="overground")
    out["overground, all nuisances"] = all_nuisances(dataclasses.replace(base, mode="overground"))
    return out


def meets(name: str, acc: Accuracy) -> bool:
    """Whether one row meets issue #3's angle and swap targets."""
    limit = CLEAN_MAE if name in CLEAN_ROWS else NUISANCE_MAE
    return max(acc.mae[k] for k in ANGLES) <= limit and acc.swaps == 0


def summary(rows: list[tuple[str, Accuracy]]) -> str:
    n = len(rows)
    ok = sum(meets(name, a) for name, a in rows)
    legs = sum(a.leg_median <= LEG_MEDIAN_PX for _, a in rows)
    mae = sum(a.mae[k] for _, a in rows for k in ANGLES) / (len(ANGLES) * n)
    return (f"rows meeting the targets {ok}/{n}; leg median ≤ {LEG_MEDIAN_PX:g} px {legs}/{n}; "
            f"swaps {sum(a.swaps for _, a in rows)}; mean MAE {mae:.2f}°")


def print_table(title: str, rows: list[tuple[str, Accuracy]]) -> None:
    cells = [(name, a.row()) for name, a in rows]
    widths = [max(len(h), *(len(r[1][i]) for r in cells)) for i, h in enumerate(HEADER)]
    name_w = max(len("scene"), *(len(r[0]) for r in cells))
    print(f"\n## {title}")
    print(" | ".join(["scene".ljust(name_w)] + [h.rjust(w) for h, w in zip(HEADER, widths, strict=True)]))
    for name, row in cells:
        print(" | ".join([name.ljust(name_w)] + [c.rjust(w) for c, w in zip(row, widths, strict=True)]))
    print(summary(rows))
    sys.stdout.flush()


def _score(job: tuple[SceneParams, TrackerParams]) -> Accuracy:
    cv2.setNumThreads(1)
    scene = render_scene(job[0])
    return evaluate(track_scene(scene, job[1]), scene)


def overrides(items: list[str]) -> dict:
    """--set NAME=VALUE pairs as TrackerParams fields (values as Python literals, else strings); a dotted
    NAME reaches into a nested parameter dataclass, e.g. front.silhouette.shadows=False."""
    out: dict = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            sys.exit(f"accuracy.py: error: --set {item!r}: expected NAME=VALUE")
        path = name.split(".")
        try:
            out[path[0]] = nested(TrackerParams(), path, literal(value), out.get(path[0]))
        except (AttributeError, TypeError) as exc:
            sys.exit(f"accuracy.py: error: --set {item!r}: expected NAME=VALUE, NAME a (dotted) "
                     f"TrackerParams field ({exc})")
    return out


def literal(value: str):
    """A --set value as a Python literal, else the string itself."""
    try:
        return ast.literal_eval(value)
    except (ValueError, SyntaxError):
        return value


def nested(params, path: list[str], value, current=None):
    """The value of field path[0] of params with path[1:] set to value (current: that field so far)."""
    names = {f.name for f in dataclasses.fields(params)}
    if path[0] not in names:
        raise AttributeError(f"{type(params).__name__} has no field {path[0]!r}")
    if len(path) == 1:
        return value
    inner = current if current is not None else getattr(params, path[0])
    deeper = None if len(path) == 2 else getattr(inner, path[1])
    return dataclasses.replace(inner, **{path[1]: nested(inner, path[1:], value, deeper)})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", type=int, nargs="+", help="several seeds (overrides --seed)")
    ap.add_argument("--jobs", type=int, default=1, help="scenes tracked at once, one process each")
    ap.add_argument("--no-ablations", action="store_true", help="only the (default or --set) tracker")
    ap.add_argument("--set", dest="params", action="append", default=[], metavar="NAME=VALUE",
                    help="a TrackerParams field for every table, e.g. predictor=none or length_cost=1")
    args = ap.parse_args()
    params = TrackerParams(**overrides(args.params))
    seeds = args.seeds or [args.seed]
    scenes = {(s, name): p for s in seeds
              for name, p in variants(SceneParams(n_frames=args.frames, seed=s)).items()}
    tables = [(f"{'tracker ' + ' '.join(args.params) if args.params else 'default tracker'} "
               f"(field {params.field}, predictor {params.predictor}), {args.frames} frames, 256x240",
               params)]
    if not args.no_ablations:
        tables += [(f"ablation: {title}", dataclasses.replace(params, **change)) for title, change in (
            ("squared potential (Eq. 3.3)", {"field": "squared"}),
            ("the paper's adaptive predictor", {"predictor": "adaptive"}),
            ("no predictor (search around the last figure)", {"predictor": "none"}),
            ("fixed predictor a = (2, -1)", {"predictor": "fixed"}))
            if change.get("predictor") != params.predictor]
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for title, tp in tables:
            t0 = time.perf_counter()
            scores = list(pool.map(_score, [(p, tp) for p in scenes.values()]))
            by_seed: dict[int, list] = {}
            for (s, name), acc in zip(scenes, scores, strict=True):
                by_seed.setdefault(s, []).append((name, acc))
            for s, rows in by_seed.items():
                print_table(f"{title}, seed {s}", rows)
            if len(by_seed) > 1:
                every = [r for rows in by_seed.values() for r in rows]
                print(f"seeds {' '.join(map(str, by_seed))}: {summary(every)}")
            print(f"({args.frames * len(scenes)} frames in {time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
