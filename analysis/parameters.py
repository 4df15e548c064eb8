"""Spatio-temporal gait parameters from the events and the used cycles, each with the count it rests on.

* Cadence = 60 / step time (steps/min); a step runs from one leg's heel strike to the other's, and
  the step time is the mean of the two legs' mean step times (so unequal counts do not bias it).
* Stance % = (toe off − heel strike) / stride time; swing % = 100 − stance %; duty factor = stance
  fraction; a duty factor below 0.5 (a flight phase) is running.
* Double support % = the time within a stride when both legs are between their heel strike and toe off.
* Asymmetry: the symmetry index SI = 100 · |X_a − X_b| / ((X_a + X_b) / 2) % (Robinson et al. 1987),
  of each leg's mean step time and of each leg's mean stance %. 0 is perfect symmetry.
* Range of motion = the mean over cycles of each cycle's max − min.
* Stride length, overground or on a treadmill: the ground moves under the camera at the stance
  foot's speed (0 overground, the belt's speed on a treadmill), so one stride covers
  d · (hip travel in the image) + ground speed × stride time. The ground speed is measured on the
  stance ankle over the middle half of the stance (foot flat: the ankle neither rolls over the heel
  nor rises over the toes there): v_ground = −d · Δx_ankle / Δt. Walking speed = stride length /
  stride time. In metres with a scale: px_per_m, or subject_height_m with the body height the
  tracked stick lengths imply (tracker.body.height_from_lengths).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cycles import Cycle, LegCycles
from .events import Event

STANCE_WINDOW = (0.25, 0.75)  # middle half of the stance, for the ground speed


@dataclass
class Parameter:
    """One gait parameter."""

    name: str
    value: float
    unit: str
    n: int  # number of cycles (or steps) it is computed from
    label: str  # human-readable, e.g. "Cadence"


def mean_n(values: list[float]) -> tuple[float, int]:
    v = [x for x in values if np.isfinite(x)]
    return (float(np.mean(v)) if v else float("nan")), len(v)


def symmetry_index(a: float, b: float) -> float:
    """Robinson's symmetry index in %: 100 |a − b| / ((a + b) / 2)."""
    if not (np.isfinite(a) and np.isfinite(b)) or a + b == 0:
        return float("nan")
    return float(100 * abs(a - b) / (0.5 * (a + b)))


def steps(events: list[Event], valid: np.ndarray, frame0: int) -> dict[str, list[float]]:
    """Step times (s) per leg: from the other leg's heel strike to this leg's, without a gap between."""
    strikes = [e for e in events if e.kind == "heel_strike"]
    out: dict[str, list[float]] = {"a": [], "b": []}
    for x, y in zip(strikes[:-1], strikes[1:], strict=True):
        if x.leg != y.leg and valid[x.frame - frame0: y.frame - frame0 + 1].all():
            out[y.leg].append(y.time_s - x.time_s)
    return out


def in_stance(leg_events: list[Event], t: float) -> bool | None:
    """Whether the leg is in stance at t (its last event before t is a heel strike); None if unknown."""
    before = [e for e in leg_events if e.time_s <= t]
    return None if not before else before[-1].kind == "heel_strike"


def double_support(c: Cycle, events: list[Event], valid: np.ndarray, frame0: int) -> float:
    """Fraction of the cycle with both legs in stance (NaN when the other leg's state is unknown)."""
    other = [e for e in events if e.leg != c.leg]
    prior = [e for e in other if e.time_s <= c.t0]
    if not prior or not valid[prior[-1].frame - frame0: c.row1 + 1].all():
        return float("nan")
    mine = [e for e in events if e.leg == c.leg]
    cuts = sorted({c.t0, c.t1, *(e.time_s for e in events if c.t0 < e.time_s < c.t1)})
    both = 0.0
    for lo, hi in zip(cuts[:-1], cuts[1:], strict=True):
        mid = 0.5 * (lo + hi)
        if in_stance(mine, mid) and in_stance(other, mid):
            both += hi - lo
    return both / c.duration


def ground_speed(c: Cycle, ankle_x: np.ndarray, times: np.ndarray, d: int) -> float:
    """Speed (px/s) of the ground under the camera: the stance ankle's over the middle of its stance."""
    stance = c.toe_off - c.t0
    ta, tb = c.t0 + STANCE_WINDOW[0] * stance, c.t0 + STANCE_WINDOW[1] * stance
    xa, xb = at(ankle_x, times, c.row0, c.row1, [ta, tb])
    return float(-d * (xb - xa) / (tb - ta))


def at(values: np.ndarray, times: np.ndarray, row0: int, row1: int, t: list[float]) -> np.ndarray:
    """values interpolated at times t from the finite samples of rows row0 − 1 … row1 + 1."""
    lo, hi = max(row0 - 1, 0), min(row1 + 2, len(values))
    v, tt = values[lo:hi], times[lo:hi]
    ok = np.isfinite(v)
    return np.interp(t, tt[ok], v[ok]) if ok.sum() >= 2 else np.full(len(t), np.nan)


def stride_length(c: Cycle, nodes: np.ndarray, times: np.ndarray, d: int) -> float:
    """Stride length (px): the hip's travel in the image plus the ground's travel under the camera."""
    h0, h1 = at(nodes[:, 6, 0], times, c.row0, c.row1, [c.t0, c.t1])
    ankle = nodes[:, 9 if c.leg == "a" else 10, 0]
    return float(d * (h1 - h0) + ground_speed(c, ankle, times, d) * c.duration)


def near(events: list[Event], starts: np.ndarray, t0: float, t1: float) -> list[Event]:
    """The events (sorted by time, their times in `starts`) between t0 and t1."""
    return events[int(np.searchsorted(starts, t0)): int(np.searchsorted(starts, t1, side="right"))]


def compute(cycles: dict[str, list[Cycle]], legs: dict[str, LegCycles], events: list[Event],
            nodes: np.ndarray, times: np.ndarray, valid: np.ndarray, frame0: int, d: int,
            px_per_m: float | None) -> list[Parameter]:
    """Every parameter (NaN with n = 0 when it cannot be computed)."""
    out: list[Parameter] = []

    def add(name: str, values: list[float] | tuple[float, int], unit: str, label: str) -> None:
        value, n = values if isinstance(values, tuple) else mean_n(values)
        out.append(Parameter(name, value, unit, n, label))

    step = steps(events, valid, frame0)
    per_leg = [m for m, k in (mean_n(step["a"]), mean_n(step["b"])) if k]
    n_st = len(step["a"]) + len(step["b"])
    st = float(np.mean(per_leg)) if per_leg else float("nan")  # each leg's steps weigh the same
    add("cadence", (60.0 / st if n_st else float("nan"), n_st), "steps/min", "Cadence")
    used = cycles["a"] + cycles["b"]
    add("stride_time", [c.duration for c in used], "s", "Stride time")
    add("step_time", (st, n_st), "s", "Step time")
    stance = {leg: [100 * (c.toe_off - c.t0) / c.duration for c in cycles[leg]] for leg in "ab"}
    add("stance_pct", stance["a"] + stance["b"], "%", "Stance")
    add("swing_pct", [100 - s for s in stance["a"] + stance["b"]], "%", "Swing")
    starts = np.array([e.time_s for e in events])
    # the other leg's state at t0 comes from its last event before: within a stride in walking
    add("double_support_pct", [100 * double_support(c, near(events, starts, c.t0 - 2 * c.duration, c.t1),
                                                    valid, frame0) for c in used], "%", "Double support")
    (sa, na), (sb, nb) = mean_n(step["a"]), mean_n(step["b"])
    add("step_time_asymmetry", (symmetry_index(sa, sb), min(na, nb)), "%", "Step time asymmetry (SI)")
    (pa, na), (pb, nb) = mean_n(stance["a"]), mean_n(stance["b"])
    add("stance_asymmetry", (symmetry_index(pa, pb), min(na, nb)), "%", "Stance asymmetry (SI)")
    duty, n_duty = mean_n([s / 100 for s in stance["a"] + stance["b"]])
    add("duty_factor", (duty, n_duty), "", "Duty factor")
    add("running", (float(duty < 0.5) if n_duty else float("nan"), n_duty), "",
        "Running (duty factor < 0.5)")
    for name in rom_names(legs):
        curves = [lc.curves[name] for lc in legs.values() if name in lc.curves]
        per_cycle = np.concatenate([np.ptp(cv, axis=1) for cv in curves]) if curves else np.array([])
        add(f"rom_{name}", list(per_cycle), "deg", f"Range of motion {name}")
    lengths = [stride_length(c, nodes, times, d) for c in used]
    speeds = [sl / c.duration for sl, c in zip(lengths, used, strict=True)]
    add("stride_length_px", lengths, "px", "Stride length")
    add("speed_px_s", speeds, "px/s", "Walking speed")
    if px_per_m:
        add("stride_length_m", [sl / px_per_m for sl in lengths], "m", "Stride length")
        add("speed_m_s", [v / px_per_m for v in speeds], "m/s", "Walking speed")
    return out


def rom_names(legs: dict[str, LegCycles]) -> list[str]:
    names: list[str] = []
    for lc in legs.values():
        names += [k for k in lc.curves if k not in names]
    return names
