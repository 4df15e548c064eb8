"""Gait cycles: heel strike → next heel strike of the same leg, time-normalised to 101 points.

A pair of consecutive heel strikes is a used cycle when the data between them has no long gap, the
leg's toe off lies between them, and it lasts at most 1.5 × the median candidate cycle of the
recording (longer means a heel strike was missed). Every rejected pair counts as excluded, and so does
each partial cycle at the edge of a stretch of data (a toe off before the first or after the last
heel strike of a stretch), since it holds a cycle that could not be completed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .events import Event
from .gaps import runs

N_POINTS = 101
MAX_CYCLE_RATIO = 1.5


@dataclass
class LegCycles:
    """Heel strike → next heel strike of one leg, time-normalised to 0..100 % (101 points)."""

    starts: list[int] = field(default_factory=list)  # frame of the starting heel strike of every used cycle
    curves: dict[str, np.ndarray] = field(default_factory=dict)  # angle name → (n_used, 101)
    mean: dict[str, np.ndarray] = field(default_factory=dict)  # angle name → (101,)
    sd: dict[str, np.ndarray] = field(default_factory=dict)  # angle name → (101,)
    toe_off_pct: float = float("nan")  # mean toe-off as % of the cycle (NaN when none)
    n_used: int = 0
    n_excluded: int = 0  # incomplete or containing gaps


@dataclass
class Cycle:
    """One used cycle: its heel strikes and toe off (times in s, rows on the frame grid)."""

    leg: str
    frame: int  # of the starting heel strike
    t0: float
    t1: float
    toe_off: float
    row0: int
    row1: int

    @property
    def duration(self) -> float:
        return self.t1 - self.t0


def find_cycles(events: list[Event], leg: str, valid: np.ndarray, frame0: int) -> tuple[list[Cycle], int]:
    """The used cycles of one leg and the number excluded; valid: per row, data without a long gap."""
    mine = [e for e in events if e.leg == leg]
    strikes = [e for e in mine if e.kind == "heel_strike"]
    all_strikes = [e for e in events if e.kind == "heel_strike"]
    durations = [b.time_s - a.time_s for lg in "ab"
                 for a, b in pairwise([e for e in all_strikes if e.leg == lg])]
    limit = MAX_CYCLE_RATIO * float(np.median(durations)) if durations else np.inf
    toe_offs = [e for e in mine if e.kind == "toe_off"]
    off_times = np.array([e.time_s for e in toe_offs])
    used, excluded = [], 0
    for a, b in pairwise(strikes):
        r0, r1 = a.frame - frame0, b.frame - frame0
        offs = toe_offs[int(np.searchsorted(off_times, a.time_s, side="right")):
                        int(np.searchsorted(off_times, b.time_s))]
        if valid[r0: r1 + 1].all() and offs and b.time_s - a.time_s <= limit:
            used.append(Cycle(leg, a.frame, a.time_s, b.time_s, offs[0].time_s, r0, r1))
        else:
            excluded += 1
    for start, stop in runs(valid):
        inside = [e for e in mine if start <= e.frame - frame0 < stop]
        kinds = [e.kind for e in inside]
        if not kinds:
            continue
        if "heel_strike" not in kinds:
            excluded += 1
            continue
        excluded += int(kinds[0] == "toe_off") + int(kinds[-1] == "toe_off")
    return used, excluded


def pairwise(items: list) -> list[tuple]:
    return list(zip(items[:-1], items[1:], strict=True))


def resample(values: np.ndarray, times: np.ndarray, row0: int, row1: int, at: np.ndarray) -> np.ndarray:
    """values linearly interpolated at times `at` from the finite samples of rows row0 − 1 … row1 + 1
    (the refined event times may fall half a frame outside row0 … row1)."""
    lo, hi = max(row0 - 1, 0), min(row1 + 2, len(values))
    t, v = times[lo:hi], values[lo:hi]
    ok = np.isfinite(v)
    return np.interp(at, t[ok], v[ok]) if ok.sum() >= 2 else np.full(len(at), np.nan)


def normalise(cycles: list[Cycle], angles: dict[str, np.ndarray], times: np.ndarray,
              n_excluded: int) -> LegCycles:
    """Time-normalised curves, mean and SD (sample SD; NaN with one cycle) of the given angles."""
    out = LegCycles(starts=[], n_used=len(cycles), n_excluded=n_excluded)
    if not cycles:
        return out
    out.starts = [c.frame for c in cycles]
    pct = np.linspace(0.0, 1.0, N_POINTS)
    for name, values in angles.items():
        curves = np.stack([resample(values, times, c.row0, c.row1, c.t0 + pct * c.duration) for c in cycles])
        out.curves[name] = curves
        out.mean[name] = curves.mean(axis=0)
        out.sd[name] = curves.std(axis=0, ddof=1) if len(cycles) > 1 else np.full(N_POINTS, np.nan)
    out.toe_off_pct = float(np.mean([100 * (c.toe_off - c.t0) / c.duration for c in cycles]))
    return out


def swing_peak_and_hip_range(cycles: LegCycles, leg: str) -> tuple[float, float]:
    """The mean cycle's knee flexion peak in swing (after its mean toe off) and hip flexion range (degrees):
    the plausibility figures of a leg's gait curves (normal walking: 45–75° and 30–55°); NaN without one."""
    knee, hip = cycles.mean.get(f"knee_flex_{leg}"), cycles.mean.get(f"hip_flex_{leg}")
    if not cycles.n_used or knee is None or hip is None or not np.isfinite(cycles.toe_off_pct):
        return float("nan"), float("nan")
    return float(np.max(knee[int(round(cycles.toe_off_pct)):])), float(np.max(hip) - np.min(hip))
