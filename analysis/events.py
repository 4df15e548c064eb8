"""Gait events from kinematics (Zeni et al. 2008, Gait & Posture 27:710–714).

Per leg, s(t) = d · (x_ankle − x_hip): the ankle's horizontal position relative to the hip along the
walking direction d. A heel strike is found at a maximum of s (foot most anterior; timed earlier,
below), a toe off at a minimum (most posterior). Being relative to the hip, s looks the same
overground and on a treadmill, and d makes it the same for both directions. Extrema are accepted only if

* they are at least half the signal's dominant period apart from the previous extremum of the same
  kind (two heel strikes of one leg cannot be closer than half a stride) — the period is measured on
  the signal itself (autocorrelation, else the spectrum's peak);
* their prominence is at least a quarter of the signal's robust peak-to-peak range (5th–95th
  percentile): a real event spans the leg's whole excursion, a tracking wobble does not;
* heel strikes and toe offs alternate (of two in a row, the more extreme is kept);
* the two legs' heel strikes are at least MIN_STEP of the period apart: of a closer pair, the strike
  out of the gait cycle's order goes (a glitch of the fit, e.g. both legs on one limb at the start).

Extrema in the first or last sample of a stretch are never taken (the true one may lie outside it).
The time of an extremum is refined to a fraction of a frame by a parabola through its three samples.

Zeni's heel strike lags the heel's contact with the floor: the ankle still swings forward relative to
the hip for a few per cent of the stride after the heel is down (4.6 % in the mocap trial of
tracker/gait_motion.py, 6.6 % in the rendered scenes; `python tools/events_accuracy.py --mocap`). The
ankle's vertical motion shows contact alike in both: its terminal-swing descent slows to half its
peak speed a constant share of the stride before the heel is down (CONTACT_AFTER_DESCENT, measured on
the mocap markers; the scenes agree to 0.2 %). A tracked ankle descends by a few integer pixels, so
one strike's descent is far noisier than its Zeni maximum: each heel strike is its Zeni maximum less
the leg's lag, the recording's mean descent-measured lag weighed against the mocap's (ZENI_LAG) by
their uncertainties. LAG_SPREAD, the prior's, is 2 % of the stride (≈ 20 ms): the order of the
between-walker spread of kinematic heel-strike offsets (Zeni et al. report 94–98 % of events within
1–2 frames at 60 Hz) and the difference between the two walkers at hand (the mocap and the scenes'
motion). On exact trajectories the strikes agree, their spread is ~0 and the measurement rules.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks

from .gaps import runs

MIN_SEPARATION = 0.5  # of the dominant period, between two extrema of one kind
MIN_PROMINENCE = 0.25  # of the robust peak-to-peak range
# of the period: the least time from one leg's heel strike to the other's. A step is half a stride in
# symmetric gait and stays above a third of it even in markedly asymmetric gait (hemiparetic step-time
# ratios up to ~2); closer strikes are a tracking glitch.
MIN_STEP = 0.25
DESCENT_WINDOW = 0.3  # of the period: the terminal-swing descent is sought this far before Zeni's strike
DESCENT_FRACTION = 0.5  # the descent has "ended" when its speed is down to this share of its peak
CONTACT_AFTER_DESCENT = 0.052  # of the period, from that instant to heel contact (mocap: 4 strikes, 4.8–5.7%)
ZENI_LAG = 0.046  # of the period, Zeni's heel strike after the heel contact (mocap: 4 strikes, 3.6–5.5%)
LAG_SPREAD = 0.02  # of the period, how far one walker's Zeni lag may lie from ZENI_LAG (see the docstring)


@dataclass
class Event:
    """One gait event."""

    leg: str  # "a" (nodes 7/9) or "b" (nodes 8/10)
    kind: str  # "heel_strike" | "toe_off"
    frame: int  # frame index (the recording's `frame` column) of the sample nearest the event
    time_s: float  # refined time: (frame + sub-frame offset) / fps


def dominant_period(s: np.ndarray) -> float | None:
    """Dominant period (samples) of the longest finite stretch of s: the first autocorrelation peak
    after its first zero crossing that reaches half the highest one, else the strongest frequency of
    the zero-padded spectrum."""
    stretches = runs(np.isfinite(s))
    if not stretches:
        return None
    a, b = max(stretches, key=lambda r: r[1] - r[0])
    x = s[a:b] - np.mean(s[a:b])
    n = len(x)
    if n < 4 or not np.any(x):
        return None
    spectrum = np.fft.rfft(x, 2 * n)
    ac = np.fft.irfft(spectrum * np.conj(spectrum), 2 * n)[:n] / np.arange(n, 0, -1)  # unbiased
    ac /= ac[0]
    cross = np.flatnonzero(ac[: n * 3 // 4] < 0)
    if len(cross):
        peaks = cross[0] + find_peaks(ac[cross[0]: n * 3 // 4])[0]
        peaks = peaks[ac[peaks] > 0]
        if len(peaks):  # the first clear peak: multiples of the period come later, noise peaks lower
            i = peaks[np.flatnonzero(ac[peaks] >= 0.5 * ac[peaks].max())[0]]
            return float(i + parabola(ac[i - 1: i + 2]))
    spec = np.abs(np.fft.rfft(x * np.hanning(n), 16 * n))
    k = int(np.argmax(spec[1:])) + 1
    return float(16 * n / k)


def parabola(y3: np.ndarray) -> float:
    """Offset (−0.5 … 0.5 samples) of the vertex of the parabola through three equally spaced samples."""
    den = y3[0] - 2 * y3[1] + y3[2]
    return 0.0 if den == 0 else float(np.clip(0.5 * (y3[0] - y3[2]) / den, -0.5, 0.5))


def extrema(s: np.ndarray, period: float | None) -> list[tuple[int, float, str]]:
    """(sample, refined sample, kind) of the accepted heel strikes (maxima) and toe offs (minima) of s."""
    finite = s[np.isfinite(s)]
    if len(finite) < 3:
        return []
    lo, hi = np.percentile(finite, [5, 95])
    prominence = MIN_PROMINENCE * (hi - lo) if hi > lo else None
    distance = max(1.0, MIN_SEPARATION * period) if period else 1.0
    found: list[tuple[int, float, str]] = []
    for a, b in runs(np.isfinite(s)):
        seg = s[a:b]
        if len(seg) < 3:
            continue
        for kind, sign in (("heel_strike", 1.0), ("toe_off", -1.0)):
            peaks, _ = find_peaks(sign * seg, distance=distance, prominence=prominence)
            found += [(a + int(p), a + p + parabola(seg[p - 1: p + 2]), kind) for p in peaks]
    return alternate(sorted(found, key=lambda e: e[1]), s)


def alternate(found: list[tuple[int, float, str]], s: np.ndarray) -> list[tuple[int, float, str]]:
    """Of consecutive extrema of the same kind, keep the more extreme one."""
    out: list[tuple[int, float, str]] = []
    for e in found:
        if out and out[-1][2] == e[2]:
            better = s[e[0]] > s[out[-1][0]] if e[2] == "heel_strike" else s[e[0]] < s[out[-1][0]]
            if better:
                out[-1] = e
            continue
        out.append(e)
    return out


def leg_signal(nodes: np.ndarray, leg: str, d: int) -> np.ndarray:
    """s = d · (x_ankle − x_hip) of one leg from nodes (n, 11, 2)."""
    ankle = 9 if leg == "a" else 10
    return d * (nodes[:, ankle, 0] - nodes[:, 6, 0])


def descent_end(height: np.ndarray, i: int, period: float) -> float | None:
    """Sample (fractional) before sample i where the ankle's descent has slowed to DESCENT_FRACTION of
    its peak speed, the peak sought in the DESCENT_WINDOW before i (cut at a gap or the start); None when
    no peak of the descent lies inside that window."""
    lo = i
    while lo > 0 and lo > i - DESCENT_WINDOW * period and np.isfinite(height[lo - 1]):
        lo -= 1
    if i >= len(height) or not np.isfinite(height[i]):
        return None
    v = np.diff(height[lo: i + 1])  # v[k]: speed between samples lo + k and lo + k + 1
    if len(v) < 3:
        return None
    k = int(np.argmin(v))
    if k == 0 or v[k] >= 0:  # the peak may lie before the window
        return None
    level = DESCENT_FRACTION * v[k]
    after = np.flatnonzero(v[k:] >= level)
    if not len(after):
        return None
    j = k + int(after[0])  # v[j - 1] < level <= v[j]
    return lo + j - 0.5 + (level - v[j - 1]) / (v[j] - v[j - 1])


def strike_lags(found: list[tuple], nodes: np.ndarray) -> dict[str, float]:
    """Zeni's lag behind heel contact (share of the period) per leg: the mean over the leg's strikes of
    (Zeni's maximum − the descent's end − CONTACT_AFTER_DESCENT), drawn toward ZENI_LAG by
    inverse-variance weighting (the walker's own lag is known to ±LAG_SPREAD before any measurement,
    the mean of n noisy strikes to ±SD/√n); ZENI_LAG with fewer than two readable strikes."""
    lags: dict[str, list[float]] = {"a": [], "b": []}
    for leg, kind, i, refined, period in found:
        if kind == "heel_strike" and period:
            end = descent_end(-nodes[:, 9 if leg == "a" else 10, 1], i, period)  # image y points down
            if end is not None:
                lags[leg].append((refined - end) / period - CONTACT_AFTER_DESCENT)
    out = {}
    for leg, x in lags.items():
        if len(x) < 2:
            out[leg] = ZENI_LAG
            continue
        var = float(np.var(x, ddof=1)) / len(x)
        w = LAG_SPREAD**2 / (LAG_SPREAD**2 + var)
        out[leg] = w * float(np.mean(x)) + (1 - w) * ZENI_LAG
    return out


def without_implausible_steps(found: list[tuple]) -> list[tuple]:
    """`found` (leg, kind, sample, refined sample, period) without the heel strikes that come closer than
    MIN_STEP periods to the other leg's (a tracking glitch, e.g. both legs on one limb where a fit
    starts). Of such a pair the one out of the gait cycle's order goes: after a heel strike, the other
    leg's next event is its toe off (double support ends); else the one further out of its leg's rhythm."""
    found = sorted(found, key=lambda e: e[3])
    strikes = [e for e in found if e[1] == "heel_strike" and e[4]]
    drop: set[int] = set()
    for x, y in zip(strikes, strikes[1:], strict=False):
        if x[0] == y[0] or id(x) in drop or id(y) in drop or y[3] - x[3] >= MIN_STEP * 0.5 * (x[4] + y[4]):
            continue
        drop.add(id(max((x, y), key=lambda e: (out_of_order(e, found), out_of_rhythm(e, strikes)))))
    return [e for e in found if id(e) not in drop]


def out_of_order(strike: tuple, found: list[tuple]) -> bool:
    """True when the other leg's first event after this heel strike is not a toe off."""
    after = [e for e in found if e[0] != strike[0] and e[3] > strike[3]]
    return bool(after) and after[0][1] != "toe_off"


def out_of_rhythm(strike: tuple, strikes: list[tuple]) -> float:
    """How far (periods) the heel strike's nearest same-leg strike is from one period away; inf without
    one."""
    leg, period = strike[0], strike[4]
    gaps = [abs(abs(e[3] - strike[3]) - period) for e in strikes if e[0] == leg and e is not strike]
    return min(gaps) / period if gaps else float("inf")


def detect(nodes: np.ndarray, frame: np.ndarray, fps: float, d: int, descent: bool = True) -> list[Event]:
    """Heel strikes and toe offs of both legs from filtered nodes (n, 11, 2) on a dense frame grid
    (descent=False: Zeni's heel strikes as they are, for comparison).

    Each heel strike is Zeni's maximum less the leg's lag (strike_lags); one that this moves before the
    recording's first frame is dropped."""
    found = []  # (leg, kind, sample, refined sample, period)
    for leg in "ab":
        s = leg_signal(nodes, leg, d)
        period = dominant_period(s)
        found += [(leg, kind, i, refined, period) for i, refined, kind in extrema(s, period)]
    found = without_implausible_steps(found)
    lag = strike_lags(found, nodes) if descent else {}
    events, n = [], len(frame)
    for leg, kind, i, refined, period in found:
        if kind == "heel_strike" and descent and period:
            refined -= lag[leg] * period
            if refined < 0:
                continue
            i = min(int(round(refined)), n - 1)
        events.append(Event(leg, kind, int(frame[i]), float((frame[0] + refined) / fps)))
    return sorted(events, key=lambda e: (e.time_s, e.leg))
