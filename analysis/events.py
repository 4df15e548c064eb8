"""Gait events from kinematics (Zeni et al. 2008, Gait & Posture 27:710–714).

Per leg, s(t) = d · (x_ankle − x_hip): the ankle's horizontal position relative to the hip along the
walking direction d. Heel strike is a maximum of s (foot most anterior), toe off a minimum (most
posterior). Being relative to the hip, s looks the same overground and on a treadmill, and d makes it
the same for both directions. Extrema are accepted only if

* they are at least half the signal's dominant period apart from the previous extremum of the same
  kind (two heel strikes of one leg cannot be closer than half a stride) — the period is measured on
  the signal itself (autocorrelation, else the spectrum's peak);
* their prominence is at least a quarter of the signal's robust peak-to-peak range (5th–95th
  percentile): a real event spans the leg's whole excursion, a tracking wobble does not;
* heel strikes and toe offs alternate (of two in a row, the more extreme is kept).

Extrema in the first or last sample of a stretch are never taken (the true one may lie outside it).
The time of an extremum is refined to a fraction of a frame by a parabola through its three samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks

from .gaps import runs

MIN_SEPARATION = 0.5  # of the dominant period, between two extrema of one kind
MIN_PROMINENCE = 0.25  # of the robust peak-to-peak range


@dataclass
class Event:
    """One gait event."""

    leg: str  # "a" (nodes 7/9) or "b" (nodes 8/10)
    kind: str  # "heel_strike" | "toe_off"
    frame: int  # frame index (the recording's `frame` column) of the extremum's sample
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


def detect(nodes: np.ndarray, frame: np.ndarray, fps: float, d: int) -> list[Event]:
    """Heel strikes and toe offs of both legs from filtered nodes (n, 11, 2) on a dense frame grid."""
    events = []
    for leg in "ab":
        s = leg_signal(nodes, leg, d)
        for i, refined, kind in extrema(s, dominant_period(s)):
            events.append(Event(leg, kind, int(frame[i]), float((frame[0] + refined) / fps)))
    return sorted(events, key=lambda e: (e.time_s, e.leg))
