"""The paper's 2D stick-figure model: node numbering, sticks, angles and the figure vector S.

Conventions (used everywhere in stickgait, rendered ground truth included):

* Coordinates are image pixels, x to the right, y down, (0, 0) the centre of the top-left pixel.
* Nodes: 0 head centre, 1 neck base, 2/3 elbows, 4/5 wrists, 6 hip, 7/8 knees, 9/10 ankles.
  Arm a = nodes 2/4, arm b = 3/5, leg a = 7/9, leg b = 8/10.
* Sticks are numbered by their far node: stick j joins ``PARENT[j + 1]`` to node ``j + 1``, pointing
  away from the head: 0 neck 0→1, 1/2 upper arms 1→2, 1→3, 3/4 forearms 2→4, 3→5, 5 trunk 1→6,
  6/7 thighs 6→7, 6→8, 8/9 shanks 7→9, 8→10.
* The orientation θ of a stick u→v is the angle from the downward vertical to v − u, positive toward the
  walking direction d (d = +1 walking to +x, −1 to −x): θ = atan2(d·Δx, Δy), in degrees.
* α0 = θ(neck); every other α_j = θ(stick j) − θ(PARENT_STICK[j]), wrapped to (−180°, 180°]:
  upper arms and thighs are measured from the trunk, forearms from their upper arm, shanks from their
  thigh, the trunk from the neck.
* Clinical angles (flexion positive): hip flexion = α6 / α7 (thigh forward of the trunk line),
  knee flexion = −α8 / −α9, shoulder flexion = α1 / α2, elbow flexion = α3 / α4,
  trunk tilt = −θ(trunk) (forward lean of the hip→neck line from the upward vertical).
* The paper's vector S = [x, y, d, h_t, h_a, h_l, h_n, α0 … α9]: (x, y) the head centre, h_t trunk,
  h_a arm (mean of upper arm and forearm), h_l leg (mean of thigh and shank), h_n neck lengths.
"""

from __future__ import annotations

import numpy as np

N_NODES = 11
N_STICKS = 10
NODE_NAMES = (
    "head", "neck", "elbow_a", "elbow_b", "wrist_a", "wrist_b",
    "hip", "knee_a", "knee_b", "ankle_a", "ankle_b",
)
PARENT = (-1, 0, 1, 1, 2, 3, 1, 6, 6, 7, 8)
STICKS = tuple((PARENT[c], c) for c in range(1, N_NODES))
STICK_NAMES = (
    "neck", "upper_arm_a", "upper_arm_b", "forearm_a", "forearm_b",
    "trunk", "thigh_a", "thigh_b", "shank_a", "shank_b",
)
# Stick each angle is measured from (-1: the vertical).
PARENT_STICK = (-1, 5, 5, 1, 2, 0, 5, 5, 6, 7)
# Order in which absolute stick orientations can be built from the relative angles.
BUILD_ORDER = (0, 5, 1, 2, 3, 4, 6, 7, 8, 9)
CLINICAL_NAMES = ("hip_flex_a", "knee_flex_a", "hip_flex_b", "knee_flex_b", "trunk_tilt")
VECTOR_NAMES = ("x", "y", "d", "h_t", "h_a", "h_l", "h_n") + tuple(f"alpha{j}" for j in range(N_STICKS))
POSE_COLUMNS = (
    ("frame", "time_s", "status", "energy")
    + tuple(f"{c}{i}" for i in range(N_NODES) for c in "xy")
    + tuple(f"alpha{j}" for j in range(N_STICKS))
    + CLINICAL_NAMES
)


def wrap_deg(a: np.ndarray | float) -> np.ndarray:
    """Wrap angles in degrees to (−180, 180]."""
    return 180.0 - np.mod(180.0 - np.asarray(a, dtype=float), 360.0)


def stick_vectors(nodes: np.ndarray) -> np.ndarray:
    """(…, 10, 2) vectors far node − near node of every stick, for nodes of shape (…, 11, 2)."""
    nodes = np.asarray(nodes, dtype=float)
    child = np.arange(1, N_NODES)
    return nodes[..., child, :] - nodes[..., list(PARENT[1:]), :]


def stick_lengths(nodes: np.ndarray) -> np.ndarray:
    """(…, 10) stick lengths in pixels."""
    return np.linalg.norm(stick_vectors(nodes), axis=-1)


def orientation(vec: np.ndarray, d: int) -> np.ndarray:
    """Orientation θ (degrees) of vectors (…, 2): from the downward vertical, positive toward d."""
    vec = np.asarray(vec, dtype=float)
    return np.degrees(np.arctan2(d * vec[..., 0], vec[..., 1]))


def segment_distances(points: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Distance of every point (n, 2) to the segment p → q (a stick)."""
    v = q - p
    t = np.clip(((points - p) @ v) / max(float(v @ v), 1e-12), 0, 1)
    return np.linalg.norm(points - (p + t[:, None] * v), axis=1)


def angles_from_nodes(nodes: np.ndarray, d: int) -> np.ndarray:
    """(…, 10) angles α0 … α9 in degrees from node positions (…, 11, 2)."""
    theta = orientation(stick_vectors(nodes), d)
    alpha = theta.copy()
    for j in range(1, N_STICKS):
        alpha[..., j] = theta[..., j] - theta[..., PARENT_STICK[j]]
    return wrap_deg(alpha)


def orientations_from_angles(alpha: np.ndarray) -> np.ndarray:
    """(…, 10) absolute stick orientations θ from the relative angles α."""
    alpha = np.asarray(alpha, dtype=float)
    theta = np.empty_like(alpha)
    for j in BUILD_ORDER:
        p = PARENT_STICK[j]
        theta[..., j] = alpha[..., j] if p < 0 else theta[..., p] + alpha[..., j]
    return theta


def nodes_from_angles(head: np.ndarray, alpha: np.ndarray, lengths: np.ndarray, d: int) -> np.ndarray:
    """(11, 2) node positions from the head centre, the angles α (10,) and per-stick lengths (10,)."""
    theta = np.radians(orientations_from_angles(alpha))
    lengths = np.asarray(lengths, dtype=float)
    nodes = np.empty((N_NODES, 2))
    nodes[0] = head
    for c in (1, 6, 2, 3, 4, 5, 7, 8, 9, 10):
        j = c - 1
        nodes[c, 0] = nodes[PARENT[c], 0] + d * lengths[j] * np.sin(theta[j])
        nodes[c, 1] = nodes[PARENT[c], 1] + lengths[j] * np.cos(theta[j])
    return nodes


def paper_lengths(lengths: np.ndarray) -> np.ndarray:
    """The paper's four lengths [h_t, h_a, h_l, h_n] from per-stick lengths (10,)."""
    lengths = np.asarray(lengths, dtype=float)
    return np.array([lengths[5], lengths[1:5].mean(), lengths[6:10].mean(), lengths[0]])


def per_stick_lengths(h_t: float, h_a: float, h_l: float, h_n: float) -> np.ndarray:
    """Per-stick lengths (10,) from the paper's four lengths (equal upper/lower limb segments)."""
    return np.array([h_n, h_a, h_a, h_a, h_a, h_t, h_l, h_l, h_l, h_l], dtype=float)


def figure_vector(nodes: np.ndarray, d: int) -> np.ndarray:
    """The paper's vector S = [x, y, d, h_t, h_a, h_l, h_n, α0 … α9] of a figure."""
    nodes = np.asarray(nodes, dtype=float)
    return np.concatenate([nodes[0], [d], paper_lengths(stick_lengths(nodes)), angles_from_nodes(nodes, d)])


def nodes_from_vector(s: np.ndarray) -> np.ndarray:
    """(11, 2) node positions of a figure vector S (limb segments of equal length, as the paper assumes)."""
    s = np.asarray(s, dtype=float)
    d = 1 if s[2] >= 0 else -1
    return nodes_from_angles(s[:2], s[7:17], per_stick_lengths(*s[3:7]), d)


def clinical_angles(alpha: np.ndarray) -> np.ndarray:
    """(…, 5) [hip_flex_a, knee_flex_a, hip_flex_b, knee_flex_b, trunk_tilt] in degrees from α (…, 10).

    The α are measured toward the walking direction already, so the result does not depend on d.
    """
    alpha = np.asarray(alpha, dtype=float)
    trunk_theta = wrap_deg(alpha[..., 0] + alpha[..., 5])
    return np.stack(
        [alpha[..., 6], -alpha[..., 8], alpha[..., 7], -alpha[..., 9], -trunk_theta], axis=-1
    )
