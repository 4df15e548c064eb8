"""Repair of leg labels the tracker swapped where the legs cross.

In walking the two ankles pass each other (relative to the hip) once per step, in mid-swing: the swing
leg moves forward, the stance leg backward, and neither reverses there. A tracker that swaps the
labels where the legs meet makes the two relative positions s = d · (x_ankle − x_hip) touch and bounce
back, both reversing at once. So wherever the legs are nearest (a local minimum of |s_a − s_b|) and,
over VELOCITY_S before and after, they move in opposite directions and both reverse, the labels are
exchanged from there on. Correct tracking (the rendered truth included) never meets that condition:
at a real crossing neither leg reverses, and where the gap between them is otherwise smallest both
move backward (double support).
"""

from __future__ import annotations

import numpy as np

from tracker.leg_identity import NODE_SWAP

from .events import leg_signal

VELOCITY_S = 0.05  # s over which the velocities before and after a crossing are taken (≪ a swing)
MIN_FRAMES = 2  # ... but never fewer frames: a 1 px-quantised fit often stands still for one frame
ANGLE_SWAP = {"hip_flex_a": "hip_flex_b", "hip_flex_b": "hip_flex_a", "knee_flex_a": "knee_flex_b",
              "knee_flex_b": "knee_flex_a"}


def swapped_frames(nodes: np.ndarray, d: int, fps: float) -> np.ndarray:
    """Per frame: whether its legs must be exchanged to undo the tracker's swaps (nodes gap-filled)."""
    n = len(nodes)
    k = max(MIN_FRAMES, int(round(VELOCITY_S * fps))) if np.isfinite(fps) else MIN_FRAMES
    swap = np.zeros(n, dtype=bool)
    sa, sb = leg_signal(nodes, "a", d), leg_signal(nodes, "b", d)
    if n < 2 * k + 1:
        return swap
    gap = np.abs(sa - sb)
    with np.errstate(invalid="ignore"):
        nearest = np.zeros(n, dtype=bool)
        nearest[1:-1] = (gap[1:-1] <= gap[:-2]) & (gap[1:-1] <= gap[2:])  # a crossing, or a touch
    finite = np.isfinite(sa) & np.isfinite(sb)
    whole = np.convolve(finite, np.ones(2 * k + 1), mode="same") == 2 * k + 1  # window i − k … i + k finite
    for i in np.flatnonzero(nearest & whole):
        if not k <= i < n - k:
            continue
        w = np.arange(i - k, i + k + 1)
        la, lb = np.where(swap[w], sb[w], sa[w]), np.where(swap[w], sa[w], sb[w])  # labels so far
        va0, va1, vb0, vb1 = la[k] - la[0], la[-1] - la[k], lb[k] - lb[0], lb[-1] - lb[k]
        if va0 * vb0 < 0 and va0 * va1 < 0 and vb0 * vb1 < 0:
            swap[i + 1:] = ~swap[i + 1:]
    return swap


def apply(nodes: np.ndarray, angles: dict[str, np.ndarray],
          swap: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Nodes and leg angles with the legs exchanged in the frames marked by swap."""
    if not swap.any():
        return nodes, angles
    out = nodes.copy()
    out[swap] = nodes[swap][:, NODE_SWAP]
    new = {}
    for name, values in angles.items():
        other = ANGLE_SWAP.get(name)
        new[name] = np.where(swap, angles[other], values) if other in angles else values
    return out, new
