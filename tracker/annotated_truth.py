"""Hand-annotated truth of real footage (frame, node, x, y, visible) and the tracker's node errors on it.

Annotated legs and arms carry labels 1/2 that are consistent over the clip but are not the tracker's
a/b: legs are scored with the one a/b ↔ 1/2 assignment that is best over the whole clip (a tracker
that swaps legs half-way pays for it); arms, often hidden and hard to label, with the best per frame.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import body
from .errors import InputError

# Annotation node name → tracker node index, for labelling 1 = a, 2 = b.
NODES = {"head": 0, "neck": 1, "elbow_1": 2, "elbow_2": 3, "wrist_1": 4, "wrist_2": 5, "hip": 6,
         "knee_1": 7, "knee_2": 8, "ankle_1": 9, "ankle_2": 10}
LEG_SWAP = np.array([0, 1, 2, 3, 4, 5, 6, 8, 7, 10, 9])
ARM_SWAP = np.array([0, 1, 3, 2, 5, 4, 6, 7, 8, 9, 10])
GROUPS = {"head": [0], "neck": [1], "hip": [6], "knees": [7, 8], "ankles": [9, 10],
          "elbows": [2, 3], "wrists": [4, 5]}


def read_truth(path: str | Path) -> dict[int, np.ndarray]:
    """{frame: (11, 2) annotated nodes in input pixels, NaN where not visible}."""
    path = Path(path)
    out: dict[int, np.ndarray] = {}
    try:
        with path.open(newline="") as f:
            for row in csv.DictReader(f):
                nodes = out.setdefault(int(row["frame"]), np.full((11, 2), np.nan))
                if row["node"] not in NODES:
                    raise InputError(path, f"unknown node {row['node']!r}")
                if int(row["visible"]):
                    nodes[NODES[row["node"]]] = float(row["x"]), float(row["y"])
    except (OSError, KeyError, ValueError) as e:
        raise InputError(path, f"not an annotation table ({e})") from None
    return out


def body_height(truth: dict[int, np.ndarray]) -> float:
    """The person's standing height (px) from the annotated head centre and ankles (body proportions)."""
    spans = [np.nanmax(n[[9, 10], 1]) - n[0, 1] for n in truth.values()]
    return float(np.nanmedian(spans)) / (1 - body.HEAD_RADIUS - body.ANKLE_HEIGHT)


@dataclass
class NodeErrors:
    """Per annotated frame and node: the Euclidean error (px) of the tracked node, NaN when not annotated
    or not tracked; and the leg assignment used (False: a = 1, True: a = 2)."""

    frames: list[int]
    errors: np.ndarray  # (frames, 11)
    legs_swapped: bool
    height: float

    def group(self, name: str) -> np.ndarray:
        """Finite errors of one node group (GROUPS)."""
        e = self.errors[:, GROUPS[name]].ravel()
        return e[np.isfinite(e)]


def node_errors(tracked: dict[int, np.ndarray], truth: dict[int, np.ndarray]) -> NodeErrors:
    """Errors of tracked nodes ({frame: (11, 2)}, input pixels) against the annotation."""
    frames = sorted(truth)
    fit = np.stack([tracked.get(f, np.full((11, 2), np.nan)) for f in frames])
    true = np.stack([truth[f] for f in frames])

    def err(t: np.ndarray) -> np.ndarray:
        return np.linalg.norm(fit - t, axis=2)

    legs = [err(true), err(true[:, LEG_SWAP])]
    swapped = bool(np.nansum(legs[1][:, 7:]) < np.nansum(legs[0][:, 7:]))
    e = legs[int(swapped)]
    arms_other = err(true[:, ARM_SWAP])[:, 2:6]
    arms = e[:, 2:6]
    better = np.nansum(arms_other, axis=1) < np.nansum(arms, axis=1)
    e[:, 2:6] = np.where(better[:, None], arms_other, arms)
    return NodeErrors(frames, e, swapped, body_height(truth))
