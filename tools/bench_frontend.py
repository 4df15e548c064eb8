"""Time every front-end stage per frame on a rendered 256×240 walking sequence, on one core.

Usage: python tools/bench_frontend.py [--frames N] [--all-nuisances]
Prints ms/frame and frames per second per stage (the shake check against the previous silhouette; the
person prior's region and the shanks' colour models learning from the true figure, as the tracker does
after an ok fit), the whole front end (shake check, silhouette → both potential fields), and the speed
ratio of the Eq. 3.4 implementation to a brute-force min over skeleton points.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import time  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from tracker.appearance_cost import AppearanceCost  # noqa: E402
from tracker.camera_shake import frame_shift  # noqa: E402
from tracker.frontend import FrontEnd, FrontEndParams  # noqa: E402
from tracker.person_identity import PersonPrior, body_region  # noqa: E402
from tracker.potential import potential_gaussian, potential_squared, sigma_field  # noqa: E402
from tracker.scene import SceneParams, all_nuisances, render_scene  # noqa: E402
from tracker.silhouette import SilhouetteParams, as_gray, segment  # noqa: E402
from tracker.skeleton import quasi_euclidean_distance, skeleton  # noqa: E402


def brute_gaussian(skel: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Eq. 3.4 by a dense min over every skeleton point, for every pixel (rows in chunks)."""
    h, w = skel.shape
    ky, kx = np.nonzero(skel)
    if ky.size == 0:
        return np.ones((h, w), np.float32)
    inv = 1.0 / (2.0 * sigma[ky, kx].astype(np.float64) ** 2)
    xs = np.arange(w, dtype=np.float64)
    out = np.empty((h, w), np.float32)
    for y in range(0, h, 8):
        yy = np.arange(y, min(y + 8, h), dtype=np.float64)
        t = ((yy[:, None, None] - ky) ** 2 + (xs[None, :, None] - kx) ** 2) * inv
        out[y:y + yy.size] = 1.0 - np.exp(-t.min(axis=2))
    return out


def per_frame(fn, inputs: list, reps: int = 3) -> float:
    """Best-of-reps mean seconds per call of fn over the inputs."""
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        for x in inputs:
            fn(x)
        best = min(best, (time.perf_counter() - t0) / len(inputs))
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--all-nuisances", action="store_true")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    params = SceneParams(n_frames=args.frames)
    scene = render_scene(all_nuisances(params) if args.all_nuisances else params)
    bg, sp = scene.background, SilhouetteParams()
    bg_ycc = cv2.cvtColor(bg, cv2.COLOR_BGR2YCrCb) if bg.ndim == 3 else None  # FrontEnd converts it once
    sils = [segment(f, bg, sp, bg_ycc)[1] for f in scene.frames]
    dists = [quasi_euclidean_distance(s) for s in sils]
    skels = [skeleton(d) for d in dists]
    sigmas = [sigma_field(k, d) for k, d in zip(skels, dists, strict=True)]
    pairs = list(zip(skels, sigmas, strict=True))
    both = FrontEnd(bg, FrontEndParams(fields=("gaussian", "squared")))
    bg_gray = as_gray(bg).astype(np.float32)
    bg_half = cv2.pyrDown(bg_gray)  # FrontEnd makes it once
    shake = [(as_gray(f), s.astype(np.uint8)) for f, s in zip(scene.frames[1:], sils, strict=False)]
    h, d = scene.params.body_px, scene.params.direction
    priors = [PersonPrior(n, np.full(len(n), 3.0), h, d) for n in scene.nodes]
    colours = AppearanceCost()
    fitted = [(cv2.cvtColor(f, cv2.COLOR_BGR2YCrCb), n, s) for f, n, s in zip(scene.frames, scene.nodes, sils,
                                                                                strict=True)]
    stages = [
        ("shake check", lambda gp: frame_shift(gp[0], bg_gray, gp[1], bg_half), shake),
        ("silhouette", lambda f: segment(f, bg, sp, bg_ycc), scene.frames),
        ("distance", quasi_euclidean_distance, sils),
        ("skeleton", skeleton, dists),
        ("sigma", lambda kd: sigma_field(*kd), list(zip(skels, dists, strict=True))),
        ("Eq. 3.4 gaussian", lambda ks: potential_gaussian(*ks), pairs),
        ("Eq. 3.3 squared", potential_squared, skels),
        ("person prior region", lambda pr: body_region(pr, bg.shape[:2]), priors),
        ("shank colour learn", lambda fit: colours.learn(fit[0], fit[1], h, d, fit[2], None), fitted),
        ("whole front end", both.process, scene.frames),
    ]
    print(f"{len(scene.frames)} frames {bg.shape[1]}x{bg.shape[0]}, one core, "
          f"mean skeleton {np.mean([k.sum() for k in skels]):.0f} px")
    for name, fn, inputs in stages:
        s = per_frame(fn, inputs)
        print(f"{name:>18}: {s * 1e3:7.3f} ms/frame {1 / s:8.0f} fps")
    few = pairs[:: max(1, len(pairs) // 5)]
    brute = per_frame(lambda ks: brute_gaussian(*ks), few, reps=1)
    fast = per_frame(lambda ks: potential_gaussian(*ks), few)
    err = max(float(np.abs(brute_gaussian(*ks) - potential_gaussian(*ks)).max()) for ks in few)
    print(f"Eq. 3.4 brute force: {brute * 1e3:.1f} ms/frame; fast/brute speed ratio {brute / fast:.0f}x, "
          f"max |difference| {err:.2e}")


if __name__ == "__main__":
    main()
