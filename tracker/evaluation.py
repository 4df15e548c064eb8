"""Tracking accuracy against a rendered scene's exact ground truth (angles, node errors, leg swaps)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import scene as scene_mod
from .figure import STICKS, segment_distances
from .leg_identity import CLINICAL_SWAP, NODE_SWAP
from .scene import Scene
from .tracking import FrameResult, Tracker, TrackerParams

LEG_NODES = (7, 8, 9, 10)
ANGLES = ("hip_flex_a", "knee_flex_a", "hip_flex_b", "knee_flex_b")
# Legs count as distinguishable when the true knees and ankles of the two legs are this many body
# heights apart in total; closer than that, "which leg is which" is not measurable in a frame.
SEPARATION = 0.04


@dataclass
class Accuracy:
    """Accuracy figures of one tracked scene."""

    frames: int  # frames with the whole body in view
    tracked: int  # … and not lost
    ok: int
    mae: dict[str, float]  # mean absolute error of each clinical angle (degrees)
    node_median: float  # px, all nodes
    node_p95: float
    leg_median: float  # px, knees and ankles
    swaps: int  # frames where leg a matches the true leg b better (legs distinguishable)

    def row(self) -> list[str]:
        return [f"{self.tracked}/{self.frames}", f"{self.ok}",
                *(f"{self.mae[k]:.2f}" for k in ANGLES),
                f"{self.node_median:.2f}", f"{self.node_p95:.2f}", f"{self.leg_median:.2f}", str(self.swaps)]


HEADER = ["tracked", "ok", *(f"{k} MAE°" for k in ANGLES),
          "node med px", "node p95 px", "leg med px", "swaps"]


def track_scene(scene: Scene, params: TrackerParams | None = None, **kwargs) -> list[FrameResult]:
    """Track every frame of a rendered scene against its background."""
    tracker = Tracker(scene.background, scene.params.fps, params or TrackerParams(), **kwargs)
    return list(tracker.run(scene.frames))


def leg_swaps(fit: np.ndarray, true: np.ndarray, min_apart: float) -> np.ndarray:
    """Per frame: leg a's fitted knee+ankle lie closer to the true leg b than to the true leg a."""
    same = np.linalg.norm(fit[:, [7, 9]] - true[:, [7, 9]], axis=2).sum(1)
    other = np.linalg.norm(fit[:, [7, 9]] - true[:, [8, 10]], axis=2).sum(1)
    apart = np.linalg.norm(true[:, [7, 9]] - true[:, [8, 10]], axis=2).sum(1) > min_apart
    return apart & (other < same)


def evaluate(results: list[FrameResult], scene: Scene) -> Accuracy:
    """Accuracy of tracking results against the scene's truth, over the frames where the whole body is
    in view and the tracker did not lose the person.

    Which tracked leg is called a is arbitrary (a silhouette does not show which leg is nearer), so
    the truth's legs are first labelled the way that fits the whole run best; a swap is then a frame
    where the tracker's legs disagree with that one labelling."""
    status = np.array([r.status for r in results])
    h, w = scene.background.shape[:2]
    margin = 0.08 * scene.params.body_px  # the head's and feet's outline reach this far past the nodes
    nodes = scene.nodes[: len(results)]
    visible = ((nodes[..., 0] >= margin) & (nodes[..., 0] < w - margin) & (nodes[..., 1] >= margin)
               & (nodes[..., 1] < h)).all(axis=1)
    tracked = (status != "lost") & visible
    fit = np.stack([r.nodes for r in results])[tracked]
    true = scene.nodes[: len(results)][tracked]
    clinical = np.stack([r.clinical for r in results])[tracked]
    if np.nansum(np.linalg.norm(fit[:, 7:] - true[:, NODE_SWAP[7:]], axis=2)) < \
            np.nansum(np.linalg.norm(fit[:, 7:] - true[:, 7:], axis=2)):
        fit, clinical = fit[:, NODE_SWAP], clinical[:, CLINICAL_SWAP]
    mae = {k: float(np.nanmean(np.abs(clinical[:, i] - scene.truth[k][: len(results)][tracked])))
           for i, k in enumerate(ANGLES)}
    err = np.linalg.norm(fit - true, axis=2)
    swaps = leg_swaps(fit, true, SEPARATION * scene.params.body_px)
    return Accuracy(int(visible.sum()), int(tracked.sum()), int(((status == "ok") & visible).sum()), mae,
                    float(np.nanmedian(err)), float(np.nanpercentile(err, 95)),
                    float(np.nanmedian(err[:, list(LEG_NODES)])), int(swaps.sum()))


def distance_to_sticks(points: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Distance of every point (n, 2) to the nearest stick of a figure."""
    best = np.full(len(points), np.inf)
    for a, b in STICKS:
        best = np.minimum(best, segment_distances(points, nodes[a], nodes[b]))
    return best


def skeleton_on_sticks(scene: Scene, skeletons: dict[int, np.ndarray], tol: float = 2.0) -> dict[int, float]:
    """Per frame whose legs do not overlap, the share of skeleton points within `tol` px of a true stick.

    Skeleton points on the feet and hands are left out: the model has no stick there (its limbs end at
    the ankles and wrists), so their skeleton branches are not expected on one."""
    params = scene.params
    pts, _ = scene_mod.image_points(params, np.arange(params.n_frames) / params.fps)
    outlines = scene_mod.part_outlines(pts, params.body_px)
    ends = [scene_mod.LABEL[n] for n in ("foot_a", "foot_b", "hand_a", "hand_b")]
    out = {}
    for i, skel in skeletons.items():
        if scene.truth["legs_overlap"][i]:
            continue
        labels = scene_mod.render_labels(outlines, i, skel.shape)
        ky, kx = np.nonzero(skel & ~np.isin(labels, ends))
        points = np.stack([kx, ky], 1).astype(float)
        out[i] = float((distance_to_sticks(points, scene.nodes[i]) <= tol).mean())
    return out
