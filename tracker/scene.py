"""Rendered side-view walking scenes with exact ground truth, to test and demo the tracker.

Conventions (angles, node numbering and signs as in tracker/figure.py):

* Image pixels, x right, y down, (0, 0) the centre of the top-left pixel. The ground is the image row
  ``ground_y``; every frame the lowest point of the feet touches it (hence the natural vertical bob).
* Direction d = +1 walks toward +x (left → right), −1 toward −x. The body is seen from its right side
  for d = +1 and its left side for d = −1, i.e. the camera always sees the same "near" side.
* Leg a (nodes 7/9) and arm a (2/4) are the NEAR limbs (drawn in front of the trunk); leg b (8/10) and
  arm b (3/5) the far ones (drawn behind it). Leg b moves half a gait cycle after leg a; each arm swings
  in counter-phase with the leg on its own side.
* Gait phase ``phase_a`` ∈ [0, 1) of leg a: 0 at the heel strike of the embedded motion
  (tracker/gait_motion.py, fitted to real gait); the cadence sets the stride period 120 / cadence s.
* A foot is on the ground (``contact_a`` / ``contact_b``) when its heel or toe is within ``CONTACT_TOL``
  body heights of the ground line (6 mm of a 1.75 m walker, about what heel pad and shoe compress under
  load; half a pixel at the default size), so events do not depend on the resolution. Events are
  physical, from the rendered feet sampled 20× finer than the frames: toe off = the foot's last point,
  the toe, leaves the ground; heel strike = the heel reaches the ground after the foot was in the air.
  ``time_s`` is the exact event time, ``frame`` the first frame at or after it.
* ``legs_overlap`` = 1 when the two legs' full silhouettes (thigh, shank, foot; occlusion ignored)
  share pixels farther than 0.6 thigh lengths from the hip (nearer, the thighs always overlap).
* Masks are the exact body pixels (camouflage holes included; shadow and distractors excluded).
* Treadmill mode keeps the hip at x = (width − 1) / 2, so d = −1 mirrors d = +1 about that column.
  Overground mode translates without slipping (the supporting sole vertex stays put, so the speed
  varies a little within a stride); the walk is centred in the frame, or starts just inside it when it
  does not fit (the body then leaves the view).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from tracker import figure, gait_motion

CONTACT_TOL = 0.0034  # × body height
SHIFT = 4  # cv2 sub-pixel bits
EVENT_OVERSAMPLING = 20
CONVENTIONS = (
    "pixels x right y down; nodes/angles as tracker/figure.py; leg a (7/9) and arm a (2/4) are the near "
    "limbs; d=+1 walks to +x; heel strike = heel reaches the ground, toe off = toe leaves it; "
    "event frame = first frame at or after time_s"
)

# Anthropometry as fractions of the body height H.
SEG = {"neck": 0.115, "trunk": 0.29, "upper_arm": 0.186, "forearm": 0.146, "thigh": 0.245, "shank": 0.246}
ANKLE_HEIGHT, FOOT_LENGTH, HEEL_FRACTION = 0.039, 0.15, 0.25
RADIUS = {
    "head": 0.065, "neck": (0.025, 0.025), "trunk": (0.07, 0.06), "upper_arm": (0.0275, 0.0275),
    "forearm": (0.0225, 0.0225), "hand": 0.024, "thigh": (0.045, 0.03), "shank": (0.03, 0.02),
}
# Foot outlines in (along the sole, up from the sole) × H. Rear foot: ankle at (0, ANKLE_HEIGHT), heel
# and ball are its two lowest vertices. Toes: from the ball (origin) to the tip, the two lowest vertices.
# Every other vertex lies above the sole between those two, so a foot's lowest point is one of them.
BALL = 0.075
REAR_FOOT = np.array([[-0.0375, 0.0], [BALL, 0.0], [BALL, 0.03], [0.025, 0.058], [-0.018, 0.065],
                      [-0.036, 0.04], [-0.0375, 0.012]])
TOES = np.array([[0.0, 0.0], [0.0375, 0.0], [0.0375, 0.012], [0.025, 0.024], [0.0, 0.03]])
# The rigid 2D foot would scrape the floor in swing with the measured angles (the real swing clears it by
# 1-2 cm thanks to pelvis motion and foot shape): the renderer adds this dorsiflexion (degrees) as a
# raised-cosine bump centred on SWING_BUMP[1] with half-width SWING_BUMP[2] (phases), and keeps the toes
# from pointing below the horizontal (they lie flat on the floor during push-off, as real toes do).
SWING_BUMP = (18.0, 0.84, 0.1)
LENGTHS = np.array([SEG[k] for k in ("neck", "upper_arm", "upper_arm", "forearm", "forearm", "trunk",
                                     "thigh", "thigh", "shank", "shank")])

# Part labels in drawing order (far limbs first); 0 is the background.
PARTS = ("arm_b_upper", "arm_b_fore", "hand_b", "leg_b_thigh", "leg_b_shank", "foot_b",
         "trunk", "neck", "head", "leg_a_thigh", "leg_a_shank", "foot_a",
         "arm_a_upper", "arm_a_fore", "hand_a")
LABEL = {name: i + 1 for i, name in enumerate(PARTS)}

SHIRTS = ((150, 95, 60), (60, 60, 150), (80, 115, 75), (95, 95, 100), (120, 70, 110))
TROUSERS = ((95, 65, 45), (55, 55, 58), (95, 125, 150), (45, 40, 70))
SKIN = ((125, 150, 195), (95, 120, 165), (65, 85, 120))
SHOES = ((40, 40, 45), (70, 90, 120), (35, 30, 30))


@dataclass
class SceneParams:
    """Everything that defines a rendered scene; the same params (seed included) give identical frames."""

    width: int = 256
    height: int = 240
    fps: float = 30.0
    n_frames: int = 90
    body_height: float | None = None  # px; None: 0.62 × height
    cadence: float = 105.0  # steps/min
    direction: int = 1
    mode: str = "treadmill"  # or "overground"
    colour: bool = True
    seed: int = 0
    start_phase: float = 0.0  # gait phase of leg a at frame 0
    noise: bool = False
    illumination: bool = False
    shadow: bool = False
    holes: bool = False
    distractors: bool = False
    jpeg: bool = False
    noise_sigma: float = 5.0
    jpeg_quality: int = 50

    @property
    def body_px(self) -> float:
        """Body height in pixels."""
        return 0.62 * self.height if self.body_height is None else float(self.body_height)

    @property
    def ground_y(self) -> float:
        """Image row of the ground line."""
        return float(round(0.9 * self.height))

    @property
    def stride_s(self) -> float:
        """Stride (gait cycle) period in seconds."""
        return 120.0 / self.cadence


NUISANCES = ("noise", "illumination", "shadow", "holes", "distractors", "jpeg")


def all_nuisances(params: SceneParams | None = None) -> SceneParams:
    """The params (default ones if None) with every nuisance switched on."""
    return dataclasses.replace(params or SceneParams(), **{k: True for k in NUISANCES})


@dataclass
class Scene:
    """A rendered scene: frames, background, exact body masks, per-frame truth and gait events."""

    params: SceneParams
    frames: list[np.ndarray]
    background: np.ndarray
    masks: list[np.ndarray]
    truth: dict[str, np.ndarray]
    nodes: np.ndarray  # (n, 11, 2)
    events: list[tuple[str, str, int, float]]  # (leg "a"/"b", "heel_strike"/"toe_off", frame, time_s)
    info: dict[str, float] = field(default_factory=dict)

    def rows(self):
        """Iterate over the truth as one dict per frame."""
        for i in range(len(self.frames)):
            yield {k: v[i] for k, v in self.truth.items()}


# ---------------------------------------------------------------- kinematics (body frame, px, Z up)

def unit(theta_deg: np.ndarray) -> np.ndarray:
    """(…, 2) world unit vectors (forward, up) of orientations from the downward vertical."""
    t = np.radians(theta_deg)
    return np.stack([np.sin(t), -np.cos(t)], axis=-1)


def body_angles(phase_a: np.ndarray) -> dict[str, np.ndarray]:
    """Absolute stick orientations θ (degrees) and foot pitches of both sides at leg a's gait phases."""
    out: dict[str, np.ndarray] = {}
    tilt = 4.0 + 1.2 * np.cos(4 * np.pi * (phase_a - 0.1))
    out["trunk"] = -tilt
    out["neck"] = -8.0 - 0.5 * (tilt - 4.0)
    thigh_mean = gait_motion.COEFFICIENTS["thigh"][0]
    for side, phase in (("a", phase_a), ("b", phase_a - 0.5)):
        thigh = gait_motion.thigh_angle(phase)
        out[f"thigh_{side}"] = thigh
        out[f"shank_{side}"] = thigh - gait_motion.knee_flexion(phase)
        amp, centre, half = SWING_BUMP
        x = np.clip((np.mod(phase, 1.0) - centre) / half, -1.0, 1.0)
        out[f"foot_{side}"] = gait_motion.foot_angle(phase) + amp * 0.5 * (1 + np.cos(np.pi * x))
        shoulder = -2.0 - 0.9 * (thigh - thigh_mean)
        elbow = 27.0 + 0.3 * (shoulder + 2.0) + 2.0 * np.sin(2 * np.pi * (phase - 0.2))
        out[f"upper_arm_{side}"] = out["trunk"] + shoulder
        out[f"forearm_{side}"] = out[f"upper_arm_{side}"] + elbow
    return out


def body_points(phase_a: np.ndarray, h: float) -> dict[str, np.ndarray]:
    """World positions (…, 2) relative to the hip of the 11 nodes and the foot outlines, for body height h."""
    ang = body_angles(phase_a)
    p: dict[str, np.ndarray] = {"hip": np.zeros(phase_a.shape + (2,))}
    p["neck"] = p["hip"] - h * SEG["trunk"] * unit(ang["trunk"])
    p["head"] = p["neck"] - h * SEG["neck"] * unit(ang["neck"])
    for s in "ab":
        p[f"elbow_{s}"] = p["neck"] + h * SEG["upper_arm"] * unit(ang[f"upper_arm_{s}"])
        p[f"wrist_{s}"] = p[f"elbow_{s}"] + h * SEG["forearm"] * unit(ang[f"forearm_{s}"])
        p[f"hand_{s}"] = p[f"wrist_{s}"] + h * 0.03 * unit(ang[f"forearm_{s}"])
        p[f"knee_{s}"] = p["hip"] + h * SEG["thigh"] * unit(ang[f"thigh_{s}"])
        p[f"ankle_{s}"] = p[f"knee_{s}"] + h * SEG["shank"] * unit(ang[f"shank_{s}"])
        rho = ang[f"foot_{s}"]
        p[f"foot_{s}"] = place(p[f"ankle_{s}"], rho, h * (REAR_FOOT - [0.0, ANKLE_HEIGHT]))
        p[f"toes_{s}"] = place(p[f"foot_{s}"][..., 1, :], np.maximum(rho, 0.0), h * TOES)
    return p


def place(origin: np.ndarray, pitch_deg: np.ndarray, local: np.ndarray) -> np.ndarray:
    """(…, k, 2) world points of a rigid outline local (k, 2) pitched by pitch_deg about origin (…, 2)."""
    rho = np.radians(pitch_deg)[..., None, None]
    along = np.concatenate([np.cos(rho), np.sin(rho)], axis=-1)  # (…, 1, 2)
    up = np.concatenate([-np.sin(rho), np.cos(rho)], axis=-1)
    return origin[..., None, :] + local[:, :1] * along + local[:, 1:] * up


def sole_z(p: dict[str, np.ndarray], s: str) -> tuple[np.ndarray, np.ndarray]:
    """World heights (Z up) of foot s's heel and toe (lower of ball and tip): its only possible contacts."""
    return p[f"foot_{s}"][..., 0, 1], p[f"toes_{s}"][..., :2, 1].min(-1)


def node_array(p: dict[str, np.ndarray]) -> np.ndarray:
    """(…, 11, 2) world node positions in figure.NODE_NAMES order."""
    names = ("head", "neck", "elbow_a", "elbow_b", "wrist_a", "wrist_b", "hip",
             "knee_a", "knee_b", "ankle_a", "ankle_b")
    return np.stack([p[n] for n in names], axis=-2)


def lowest_z(p: dict[str, np.ndarray]) -> np.ndarray:
    """Height of the lowest point of both feet relative to the hip (heel or toe vertex)."""
    return np.minimum.reduce([*sole_z(p, "a"), *sole_z(p, "b")])


def support_travel(params: SceneParams, t: np.ndarray) -> np.ndarray:
    """Forward hip travel (px) at times t for overground walking without slipping.

    On a grid 20× finer than the frames, the hip advances by exactly as much as the lowest sole vertex
    (heel, ball or toe tip of the supporting foot, the pivot) moves backward relative to the hip.
    """
    step = 1.0 / (params.fps * EVENT_OVERSAMPLING)
    grid = np.arange(0.0, max(float(np.max(t)), 0.0) + 2 * step, step)
    p = body_points(np.mod(params.start_phase + grid / params.stride_s, 1.0), params.body_px)
    verts = np.concatenate([p["foot_a"][:, :1], p["toes_a"][:, :2], p["foot_b"][:, :1], p["toes_b"][:, :2]],
                           axis=1)  # (n, 6, 2)
    pivot = np.argmin(verts[:, :, 1], axis=1)[:-1]
    rows = np.arange(len(pivot))
    advance = verts[rows, pivot, 0] - verts[rows + 1, pivot, 0]
    return np.interp(t, grid, np.concatenate([[0.0], np.cumsum(advance)]))


def walking_speed(params: SceneParams) -> float:
    """Mean overground speed (px/s) over one stride."""
    return float(support_travel(params, np.array([params.stride_s]))[0] / params.stride_s)


# ---------------------------------------------------------------- trajectories in the image

def image_points(params: SceneParams, t: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Image positions of all body points at times t, and leg a's phase."""
    phase = np.mod(params.start_phase + t / params.stride_s, 1.0)
    p = body_points(phase, params.body_px)
    hip_y = params.ground_y + lowest_z(p)
    hip_x = np.full(t.shape, (params.width - 1) / 2.0)
    if params.mode == "overground":
        travel = support_travel(params, (params.n_frames - 1) / params.fps + np.zeros(1))[0]
        margin = 0.35 * params.body_px
        fits = travel + 2 * margin <= params.width
        start = (params.width - 1 - travel) / 2.0 if fits else margin
        along = start + support_travel(params, t)
        hip_x = along if params.direction > 0 else params.width - 1 - along
    elif params.mode != "treadmill":
        raise ValueError(f"mode must be 'treadmill' or 'overground', not {params.mode!r}")
    d = params.direction
    out = {}
    for k, v in p.items():
        shape = (-1,) + (1,) * (v.ndim - 2)
        out[k] = np.stack([hip_x.reshape(shape) + d * v[..., 0], hip_y.reshape(shape) - v[..., 1]], axis=-1)
    return out, phase


def gait_events(params: SceneParams) -> tuple[list[tuple[str, str, int, float]], np.ndarray]:
    """Physical heel strikes / toe offs from finely sampled rendered feet, and per-frame contact (n, 2)."""
    step = 1.0 / (params.fps * EVENT_OVERSAMPLING)
    t = np.arange(0, (params.n_frames - 1) / params.fps + step / 2, step)
    pts, _ = image_points(params, t)
    events, contact = [], []
    for leg in "ab":
        heel = params.ground_y - pts[f"foot_{leg}"][:, 0, 1]
        toe = params.ground_y - pts[f"toes_{leg}"][:, :2, 1].max(-1)
        tol = CONTACT_TOL * params.body_px
        for kind, i, height in foot_events(heel, toe, tol):
            ti = t[i] + step * (height[i] - tol) / (height[i] - height[i + 1])
            events.append((leg, kind, int(math.ceil(ti * params.fps - 1e-9)), float(ti)))
        contact.append(np.minimum(heel, toe)[::EVENT_OVERSAMPLING] <= tol)
    events.sort(key=lambda e: (e[3], e[0]))
    return events, np.stack(contact, axis=-1)


def foot_events(heel: np.ndarray, toe: np.ndarray, tol: float) -> list[tuple[str, int, np.ndarray]]:
    """(kind, sample i before the crossing, the height that crosses tol) of one foot's events.

    Toe off: the whole foot leaves the ground (the toe last). Heel strike: the first heel contact after
    the foot was in the air; a heel rising and settling again during stance is no event.
    """
    out = []
    on_ground = np.minimum(heel, toe) <= tol
    heel_down = heel <= tol
    airborne = not on_ground[0]
    for i in range(len(heel) - 1):
        if on_ground[i] and not on_ground[i + 1]:
            out.append(("toe_off", i, toe))
            airborne = True
        elif airborne and heel_down[i + 1] and not heel_down[i]:
            out.append(("heel_strike", i, heel))
            airborne = False
        elif airborne and on_ground[i + 1]:
            airborne = False  # landed toe first: no heel strike until the foot has been off again
    return out


# ---------------------------------------------------------------- drawing

def capsule(p: np.ndarray, q: np.ndarray, r1: float, r2: float, k: int = 9) -> np.ndarray:
    """(…, 2k, 2) outline of a tapered capsule from p (radius r1) to q (radius r2)."""
    dvec = q - p
    length = np.maximum(np.linalg.norm(dvec, axis=-1, keepdims=True), 1e-9)
    u = dvec / length
    n = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    g = np.arcsin(np.clip((r1 - r2) / length, -1, 1))  # (…, 1): tangent lines of unequal radii
    s = np.linspace(0.0, 1.0, k)
    a_q = -(np.pi / 2 - g) + s * (np.pi - 2 * g)
    a_p = (np.pi / 2 - g) + s * (np.pi + 2 * g)

    def arc(c: np.ndarray, r: float, a: np.ndarray) -> np.ndarray:
        cos, sin = np.cos(a)[..., None], np.sin(a)[..., None]
        return c[..., None, :] + r * (cos * u[..., None, :] + sin * n[..., None, :])

    return np.concatenate([arc(q, r2, a_q), arc(p, r1, a_p)], axis=-2)


def disc(c: np.ndarray, r: float, k: int = 20) -> np.ndarray:
    """(…, k, 2) outline of a disc."""
    a = np.linspace(0, 2 * np.pi, k, endpoint=False)
    return c[..., None, :] + r * np.stack([np.cos(a), np.sin(a)], axis=-1)


def part_outlines(pts: dict[str, np.ndarray], h: float) -> dict[str, np.ndarray]:
    """Image outlines (n, k, 2) of every body part."""
    def cap(name: str, a: str, b: str) -> np.ndarray:
        r1, r2 = RADIUS[name]
        return capsule(pts[a], pts[b], r1 * h, r2 * h)

    out = {"trunk": cap("trunk", "neck", "hip"), "neck": cap("neck", "head", "neck"),
           "head": disc(pts["head"], RADIUS["head"] * h)}
    for s in "ab":
        out[f"arm_{s}_upper"] = cap("upper_arm", "neck", f"elbow_{s}")
        out[f"arm_{s}_fore"] = cap("forearm", f"elbow_{s}", f"wrist_{s}")
        out[f"hand_{s}"] = disc(pts[f"hand_{s}"], RADIUS["hand"] * h, 12)
        out[f"leg_{s}_thigh"] = cap("thigh", "hip", f"knee_{s}")
        out[f"leg_{s}_shank"] = cap("shank", f"knee_{s}", f"ankle_{s}")
        out[f"foot_{s}"] = pts[f"foot_{s}"]
        out[f"toes_{s}"] = pts[f"toes_{s}"]
    return out


def fixed(poly: np.ndarray) -> np.ndarray:
    """Float outline → int32 fixed-point points for cv2 with SHIFT."""
    return np.round(poly * (1 << SHIFT)).astype(np.int32)


def fill(img: np.ndarray, poly: np.ndarray, value: int) -> None:
    """Fill one outline (k, 2) into img."""
    cv2.fillPoly(img, [fixed(poly)], int(value), lineType=cv2.LINE_8, shift=SHIFT)


def render_labels(outlines: dict[str, np.ndarray], i: int, shape: tuple[int, int]) -> np.ndarray:
    """Part-label image of frame i (0 background, LABEL[part] where that part is visible)."""
    labels = np.zeros(shape, np.uint8)
    for name in PARTS:
        fill(labels, outlines[name][i], LABEL[name])
        if name.startswith("foot"):
            fill(labels, outlines["toes" + name[4:]][i], LABEL[name])
    return labels


def legs_overlap(outlines: dict[str, np.ndarray], hip: np.ndarray, radius: float,
                 shape: tuple[int, int]) -> int:
    """Pixels shared by the two legs' full silhouettes outside a disc of the given radius at the hip."""
    legs = []
    for s in "ab":
        m = np.zeros(shape, np.uint8)
        for part in (f"leg_{s}_thigh", f"leg_{s}_shank", f"foot_{s}", f"toes_{s}"):
            fill(m, outlines[part], 1)
        legs.append(m)
    both = legs[0] & legs[1]
    fill(both, disc(hip, radius, 24), 0)
    return int(np.count_nonzero(both))


def clothes_palette(seed: int) -> np.ndarray:
    """(len(PARTS) + 1, 3) BGR colour of each label; the far limbs slightly darker."""
    rng = np.random.default_rng([seed, 1])
    pick = {k: np.array(c[rng.integers(len(c))], float)
            for k, c in (("shirt", SHIRTS), ("trousers", TROUSERS), ("skin", SKIN), ("shoes", SHOES))}
    kind = {"arm_upper": "shirt", "arm_fore": "shirt", "hand": "skin", "leg_thigh": "trousers",
            "leg_shank": "trousers", "foot": "shoes", "trunk": "shirt", "neck": "skin", "head": "skin"}
    pal = np.zeros((len(PARTS) + 1, 3))
    for name, lab in LABEL.items():
        base = name.replace("_a", "").replace("_b", "")
        shade = 0.8 if "_b" in name else 1.0
        pal[lab] = pick[kind[base]] * shade * (0.95 if base == "trunk" else 1.0)
    return np.clip(pal, 0, 255).astype(np.uint8)


def make_background(params: SceneParams) -> np.ndarray:
    """Static textured background (wall with soft bands and a floor of another tone), BGR uint8."""
    rng = np.random.default_rng([params.seed, 2])
    h, w = params.height, params.width
    y = np.arange(h, dtype=float)[:, None]
    floor_top = params.ground_y - 0.12 * h
    wall = np.array([185.0, 190.0, 195.0]) + rng.uniform(-15, 15, 3)
    floor = np.array([115.0, 125.0, 135.0]) + rng.uniform(-15, 15, 3)
    blend = 1.0 / (1.0 + np.exp(-(y - floor_top) / 1.5))
    img = (1 - blend)[..., None] * wall + blend[..., None] * floor
    bands = 12.0 * np.sin(2 * np.pi * y / rng.uniform(35, 60) + rng.uniform(0, 6.3)) * (1 - blend)
    img = img + bands[..., None]
    for scale, amp in ((12, 7.0), (40, 10.0)):
        coarse = rng.normal(0.0, 1.0, (h // scale + 2, w // scale + 2)).astype(np.float32)
        img = img + amp * cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC)[..., None]
    for _ in range(2):  # soft vertical structure (door frame / pillar edges)
        x0, width = rng.uniform(0, w), rng.uniform(6, 20)
        x = np.arange(w, dtype=float)[None, :]
        edge = 1.0 / (1.0 + np.exp(-(x - x0) / 1.0)) - 1.0 / (1.0 + np.exp(-(x - x0 - width) / 1.0))
        img = img - rng.uniform(15, 30) * (edge * (1 - blend))[..., None]
    img = np.clip(img, 0, 255).astype(np.uint8)
    return img if params.colour else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)


# ---------------------------------------------------------------- nuisances

HOLES = (("trunk", "neck", "hip", 0.45, -0.35), ("leg_a_thigh", "hip", "knee_a", 0.55, 0.2),
         ("trunk", "neck", "hip", 0.8, 0.4))  # part, stick ends, fraction along, offset × part radius


def apply_holes(frame: np.ndarray, background: np.ndarray, labels: np.ndarray,
                pts: dict[str, np.ndarray], i: int, h: float) -> None:
    """Camouflage: a few clothing patches take the colour of the background behind them."""
    for part, a, b, frac, off in HOLES:
        p, q = pts[a][i], pts[b][i]
        u = (q - p) / max(np.linalg.norm(q - p), 1e-9)
        c = p + frac * (q - p) + off * 0.06 * h * np.array([-u[1], u[0]])
        m = np.zeros(labels.shape, np.uint8)
        fill(m, disc(c, 0.028 * h), 1)
        sel = (m > 0) & (labels == LABEL[part])
        frame[sel] = background[sel]


def shadow_map(params: SceneParams, pts: dict[str, np.ndarray], i: int) -> np.ndarray:
    """Soft darkening factor (H, W) of the cast shadow under and behind both feet."""
    h = params.body_px
    m = np.zeros((params.height, params.width), np.float32)
    for s in "ab":
        heel, tip = pts[f"foot_{s}"][i, 0], pts[f"toes_{s}"][i, 1]
        lift = params.ground_y - max(heel[1], tip[1])
        cx = 0.5 * (heel[0] + tip[0]) - params.direction * 0.06 * h
        strength = 0.45 * math.exp(-lift / (0.08 * h))
        centre = (int(round(cx * 16)), int(round((params.ground_y + 1) * 16)))
        axes = (int(0.11 * h * 16), int(0.018 * h * 16))
        cv2.ellipse(m, centre, axes, 0, 0, 360, strength, -1, cv2.LINE_AA, SHIFT)
    return cv2.GaussianBlur(m, (0, 0), 2.0)


def distractor_tracks(params: SceneParams) -> list[tuple[np.ndarray, np.ndarray, float, int]]:
    """A few small blobs away from the person: (start xy, velocity px/frame, radius, grey value)."""
    rng = np.random.default_rng([params.seed, 3])
    top = params.ground_y - params.body_px - 8
    band = (4.0, top) if top > 10 else (params.ground_y + 6, params.height - 4)
    tracks = []
    for k in range(3):
        xy = np.array([rng.uniform(5, params.width - 5), rng.uniform(*band)])
        vel = np.zeros(2) if k == 0 else np.array([rng.uniform(-2, 2), 0.0])
        tracks.append((xy, vel, float(rng.uniform(1.5, 3.0)), int(rng.choice([30, 60, 230]))))
    return tracks


def draw_distractors(frame: np.ndarray, tracks: list, i: int, width: int) -> None:
    """Draw the distractor blobs at frame i (moving ones wrap around horizontally)."""
    for xy, vel, r, value in tracks:
        x, y = xy + i * vel
        x = np.mod(x, width)
        colour = (value,) * (3 if frame.ndim == 3 else 1)
        cv2.circle(frame, (int(round(x * 16)), int(round(y * 16))), int(r * 16), colour, -1, cv2.LINE_AA,
                   SHIFT)


def illumination_gain(params: SceneParams, i: int) -> float:
    """Global gain: a smooth dip to 70 % and back over the clip."""
    return 1.0 - 0.3 * math.sin(math.pi * i / max(params.n_frames - 1, 1)) ** 2


def finish(params: SceneParams, frame: np.ndarray, i: int, rng: np.random.Generator) -> np.ndarray:
    """Sensor nuisances on a composed frame: illumination gain, noise, JPEG round trip."""
    img = frame.astype(np.float32)
    if params.illumination:
        img *= illumination_gain(params, i)
    if params.noise:
        img += rng.normal(0.0, params.noise_sigma, img.shape).astype(np.float32)
    out = np.clip(np.round(img), 0, 255).astype(np.uint8)
    if params.jpeg:
        ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, params.jpeg_quality])
        out = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    return out


# ---------------------------------------------------------------- the scene

def pose_columns(nodes: np.ndarray, direction: int, fps: float) -> dict[str, np.ndarray]:
    """frame, time_s, node, α and clinical columns (figure.POSE_COLUMNS naming) of (n, 11, 2) nodes."""
    n = len(nodes)
    alpha = figure.angles_from_nodes(nodes, direction)
    clinical = figure.clinical_angles(alpha)
    out: dict[str, np.ndarray] = {"frame": np.arange(n), "time_s": np.arange(n) / fps}
    for i in range(figure.N_NODES):
        out[f"x{i}"], out[f"y{i}"] = nodes[:, i, 0], nodes[:, i, 1]
    for j in range(figure.N_STICKS):
        out[f"alpha{j}"] = alpha[:, j]
    for j, name in enumerate(figure.CLINICAL_NAMES):
        out[name] = clinical[:, j]
    return out


def truth_table(params: SceneParams, nodes: np.ndarray, phase: np.ndarray, contact: np.ndarray,
                overlap: np.ndarray) -> dict[str, np.ndarray]:
    """Per-frame ground truth columns (figure.POSE_COLUMNS naming plus the scene's own columns)."""
    truth = pose_columns(nodes, params.direction, params.fps)
    truth["phase_a"] = phase
    truth["contact_a"], truth["contact_b"] = contact[:, 0].astype(int), contact[:, 1].astype(int)
    truth["legs_overlap"] = (overlap > 0).astype(int)
    truth["legs_overlap_px"] = overlap
    return truth


def check_params(params: SceneParams) -> None:
    """Reject parameters that cannot give a scene."""
    if params.direction not in (1, -1):
        raise ValueError(f"direction must be +1 or -1, not {params.direction}")
    if params.width < 16 or params.height < 16 or params.n_frames < 1 or params.fps <= 0:
        raise ValueError("width and height must be ≥ 16, n_frames ≥ 1 and fps > 0")
    if not 0 < params.body_px <= 0.9 * params.height or params.cadence <= 0:
        raise ValueError("body height must be in (0, 0.9 × frame height] and cadence > 0")


def render_scene(params: SceneParams) -> Scene:
    """Render the walking scene described by params, with its exact ground truth."""
    check_params(params)
    h, shape = params.body_px, (params.height, params.width)
    t = np.arange(params.n_frames) / params.fps
    pts, phase = image_points(params, t)
    nodes = node_array(pts)
    events, contact = gait_events(params)
    outlines = part_outlines(pts, h)
    background = make_background(params)
    palette = clothes_palette(params.seed)
    if not params.colour:
        palette = cv2.cvtColor(palette[None], cv2.COLOR_BGR2GRAY)[0]
    tracks = distractor_tracks(params)
    noise_rng = np.random.default_rng([params.seed, 4])
    frames, masks, overlap = [], [], np.zeros(params.n_frames, int)
    for i in range(params.n_frames):
        labels = render_labels(outlines, i, shape)
        body = labels > 0
        frame = np.where(body[..., None] if params.colour else body, palette[labels], background)
        if params.holes:
            apply_holes(frame, background, labels, pts, i, h)
        if params.shadow:
            dark = 1.0 - shadow_map(params, pts, i) * ~body
            frame = np.round(frame * (dark[..., None] if params.colour else dark)).astype(np.uint8)
        if params.distractors:
            draw_distractors(frame, tracks, i, params.width)
        frames.append(finish(params, frame, i, noise_rng))
        masks.append(body)
        overlap[i] = legs_overlap({k: v[i] for k, v in outlines.items()}, pts["hip"][i],
                                  0.6 * SEG["thigh"] * h, shape)
    truth = truth_table(params, nodes, phase, contact, overlap)
    info = {"body_height_px": h, "ground_y": params.ground_y, "stride_s": params.stride_s,
            "speed_px_s": walking_speed(params) if params.mode == "overground" else 0.0}
    return Scene(params, frames, background, masks, truth, nodes, events, info)


def format_value(v: object) -> str:
    """Exact, shortest text of a truth value (ints stay ints)."""
    return str(int(v)) if isinstance(v, np.integer | int) else repr(float(v))


def write_scene(scene: Scene, out_dir: str | Path) -> Path:
    """Write frames, background, masks, truth.csv, events.csv and scene.json to out_dir."""
    out = Path(out_dir)
    (out / "masks").mkdir(parents=True, exist_ok=True)
    for i, (frame, mask) in enumerate(zip(scene.frames, scene.masks, strict=True)):
        cv2.imwrite(str(out / f"frame_{i:04d}.png"), frame)
        cv2.imwrite(str(out / "masks" / f"mask_{i:04d}.png"), mask.astype(np.uint8) * 255)
    cv2.imwrite(str(out / "background.png"), scene.background)
    cols = list(scene.truth)
    lines = [",".join(cols)] + [",".join(format_value(r[c]) for c in cols) for r in scene.rows()]
    (out / "truth.csv").write_text("\n".join(lines) + "\n")
    ev = ["leg,event,frame,time_s"] + [f"{leg},{kind},{f},{ts!r}" for leg, kind, f, ts in scene.events]
    (out / "events.csv").write_text("\n".join(ev) + "\n")
    meta = dataclasses.asdict(scene.params) | scene.info | {"conventions": CONVENTIONS}
    (out / "scene.json").write_text(json.dumps(meta, indent=2) + "\n")
    return out


# ---------------------------------------------------------------- command line

def add_scene_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `stickgait scene OUT_DIR`: every SceneParams field."""
    d, add = SceneParams(), parser.add_argument
    parser.add_argument("out_dir", type=Path, help="output folder")
    parser.add_argument("--width", type=int, default=d.width, help="frame width (px)")
    parser.add_argument("--height", type=int, default=d.height, help="frame height (px)")
    parser.add_argument("--fps", type=float, default=d.fps, help="frame rate")
    parser.add_argument("--frames", type=int, default=d.n_frames, help="number of frames")
    parser.add_argument("--direction", type=int, choices=(1, -1), default=d.direction,
                        help="+1 walks left to right, -1 right to left")
    parser.add_argument("--mode", choices=("treadmill", "overground"), default=d.mode,
                        help="walk in place (hip fixed) or translate")
    add("--body-height", type=float, default=None, help="body height (px; default 0.62 × height)")
    parser.add_argument("--cadence", type=float, default=d.cadence, help="steps per minute")
    add("--start-phase", type=float, default=d.start_phase, help="gait phase of leg a at frame 0")
    parser.add_argument("--gray", dest="colour", action="store_false", help="grayscale frames")
    parser.add_argument("--colour", dest="colour", action="store_true", help="colour frames (default)")
    add("--seed", type=int, default=d.seed, help="random seed (clothes, background, nuisances)")
    for name in NUISANCES:
        parser.add_argument(f"--{name}", action="store_true", help=f"add the {name} nuisance")
    add("--noise-sigma", type=float, default=d.noise_sigma, help="sensor noise SD (grey levels)")
    parser.add_argument("--jpeg-quality", type=int, default=d.jpeg_quality, help="JPEG quality of --jpeg")
    parser.add_argument("--all-nuisances", action="store_true", help="switch every nuisance on")
    parser.set_defaults(colour=d.colour)


def params_from_args(ns: argparse.Namespace) -> SceneParams:
    """SceneParams from the options of add_scene_arguments."""
    params = SceneParams(
        width=ns.width, height=ns.height, fps=ns.fps, n_frames=ns.frames, body_height=ns.body_height,
        cadence=ns.cadence, direction=ns.direction, mode=ns.mode, colour=ns.colour, seed=ns.seed,
        start_phase=ns.start_phase, noise_sigma=ns.noise_sigma, jpeg_quality=ns.jpeg_quality,
        **{k: getattr(ns, k) for k in NUISANCES},
    )
    return all_nuisances(params) if ns.all_nuisances else params
