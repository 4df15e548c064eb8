"""Gait analysis of a recording: angles, events, cycles, parameters, normal reference and scores.

Steps (each in its own module): read the poses table (recording) → frames whose status is not `ok`
are gaps; gaps up to max_gap_s are interpolated, longer ones split the data (gaps) → leg labels the
tracker swapped where the legs meet are exchanged back (leg_labels; `nodes` and `raw_angles` are the
recorded ones relabelled, and a message says where) → zero-lag
Butterworth low-pass per stretch (lowpass) of the nodes and the angles → Zeni events on the filtered
ankle−hip signals (events) → heel-strike-to-heel-strike cycles, 101 points (cycles) → parameters
(parameters) → Schwartz 2008 normal curves (normal) → GVS / GPS (scores).

Only the poses table is read (never images), so it is fast, and a .mcap, .rrd and .poses.csv of the
same run give the same numbers (the table is float32-identical in all three; times are frame / fps).
A recording with no complete cycle gives empty cycles, NaN parameters and a message, not an error.

Interface notes (agreed interface kept; additions only): `analyse_table(table, meta, source, options)`
analyses a table already in memory (a scene's truth); `GaitAnalysis.parameter(name)`; `status` may be
"missing" on the dense frame grid and `quality` counts it; `time_s` is frame / fps; `Event.frame` is
the frame of the sample nearest the event, `Event.time_s` its sub-frame time; `nodes` and `raw_angles` have
the legs relabelled where the tracker swapped them (a message says from which frames).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from recorders.readers import read_recording
from tracker import body

from . import normal as normal_mod
from .angles import leg_angle_names, raw_angles
from .cycles import Cycle, LegCycles, find_cycles, normalise
from .events import Event, detect, leg_signal
from .gaps import bridgeable, fill, max_gap_frames
from .leg_labels import apply as relabel
from .leg_labels import swapped_frames
from .lowpass import design, filtfilt_segments
from .options import AnalysisOptions
from .parameters import Parameter, compute
from .recording import Recording, from_table
from .scores import scores as score

__all__ = ["AnalysisOptions", "Event", "GaitAnalysis", "LegCycles", "Parameter", "analyse", "analyse_table"]


@dataclass
class GaitAnalysis:
    """Everything the report shows about one recording."""

    source: str  # the recording's path
    meta: dict  # run metadata as read back (fps, input, frame size, version, …)
    fps: float
    direction: int  # +1 walking to +x, −1 to −x
    frame: np.ndarray  # (n,) int frame indices
    time_s: np.ndarray  # (n,) frame / fps
    status: np.ndarray  # (n,) str; "missing" for frames absent from the recording
    nodes: np.ndarray  # (n, 11, 2) fitted node positions, input pixels, NaN where not tracked
    angles: dict[str, np.ndarray]  # cleaned (gap-filled, low-pass) per-frame angles, NaN in long gaps
    raw_angles: dict[str, np.ndarray]  # as recorded
    events: list[Event]
    cycles: dict[str, LegCycles]  # "a", "b"
    parameters: list[Parameter]
    normal_band: str  # Schwartz 2008 speed band used, e.g. "Free"
    normal: dict[str, tuple[np.ndarray, np.ndarray]]  # clinical angle name → (mean, sd), 101 points
    scores: dict[str, float]  # "GVS knee_flex_a", …, "GPS" (degrees)
    quality: dict[str, int | float]  # frames, ok, low_confidence, lost, missing, gaps_filled, cycles_…
    messages: list[str]

    def parameter(self, name: str) -> Parameter:
        """The parameter called name (KeyError if absent)."""
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    def to_dict(self) -> dict:
        """Every number, JSON-serialisable (NaN → None)."""
        return {f.name: plain(getattr(self, f.name)) for f in fields(self)}


def plain(value: Any) -> Any:
    """A JSON-ready copy: arrays → lists, dataclasses → dicts, NaN/inf → None."""
    if hasattr(value, "__dataclass_fields__"):
        return {f.name: plain(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "f":
            out = value.astype(object)
            out[~np.isfinite(value)] = None
            return out.tolist()
        return value.tolist()
    if isinstance(value, np.generic):
        return plain(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def analyse(path: str | Path, options: AnalysisOptions | None = None) -> GaitAnalysis:
    """Read a .mcap/.rrd/.poses.csv with recorders.readers.read_recording and analyse it."""
    table, meta = read_recording(path)
    return analyse_table(table, meta, str(path), options)


def analyse_table(table: dict[str, np.ndarray], meta: dict[str, Any], source: str = "",
                  options: AnalysisOptions | None = None) -> GaitAnalysis:
    """Analyse a poses table (figure.POSE_COLUMNS) with its metadata, e.g. a rendered scene's truth."""
    opt = options or AnalysisOptions()
    rec = from_table(table, meta, opt.direction)
    messages: list[str] = []
    if rec.direction_source in ("hip motion", "default"):
        messages.append(f"walking direction {rec.direction:+d} taken from the {rec.direction_source}")
    times = rec.frame / rec.fps if np.isfinite(rec.fps) else np.full(len(rec.frame), np.nan)
    if not np.isfinite(rec.fps) and len(rec.frame):
        messages.append("frame rate unknown (no fps in the metadata and too few timed frames): no events")
    raw = raw_angles(rec)
    good = (rec.status == "ok") & np.isfinite(rec.nodes[:, [6, 9, 10], :]).all(axis=(1, 2))
    max_gap = max_gap_frames(opt.max_gap_s, rec.fps)
    bridged = bridgeable(good, max_gap)
    valid = good | bridged
    sos = design(rec.fps, opt.cutoff_hz, opt.filter_order)
    if sos is None and np.isfinite(rec.fps):
        messages.append(f"low-pass skipped: cut-off {opt.cutoff_hz:g} Hz is not below Nyquist "
                        f"({rec.fps / 2:g} Hz at {rec.fps:g} fps)")
    filled = fill(rec.nodes, good, max_gap)
    swap = swapped_frames(filled, rec.direction, rec.fps)
    if swap.any():
        at = [int(rec.frame[i]) for i in np.flatnonzero(np.diff(swap.astype(int))) + 1]
        messages.append(f"leg labels exchanged where the tracker swapped the legs: from frame "
                        f"{', '.join(map(str, at))} (the recording's legs a/b are relabelled)")
    recorded_nodes, raw = relabel(rec.nodes, raw, swap)
    filled, _ = relabel(filled, {}, swap)
    nodes = filtfilt_segments(filled, sos)
    angles = {k: filtfilt_segments(fill(v, good, max_gap), sos) for k, v in raw.items()}
    analysable = np.isfinite(rec.fps) and len(rec.frame) > 0
    events = detect(nodes, rec.frame, rec.fps, rec.direction) if analysable else []
    frame0 = int(rec.frame[0]) if len(rec.frame) else 0
    used: dict[str, list[Cycle]] = {}
    legs: dict[str, LegCycles] = {}
    for leg in "ab":
        used[leg], excluded = find_cycles(events, leg, valid, frame0)
        names = leg_angle_names(list(angles), leg)
        legs[leg] = normalise(used[leg], {k: angles[k] for k in names}, times, excluded)
    px_per_m = scale(rec, good, opt, messages)
    parameters = compute(used, legs, events, nodes, times, valid, frame0, rec.direction, px_per_m)
    if not used["a"] and not used["b"]:
        strikes = sum(e.kind == "heel_strike" for e in events)
        messages.append(f"no complete gait cycle: {strikes} heel strikes "
                        f"found in {len(rec.frame)} frames ({int(good.sum())} ok); parameters and scores "
                        "need a heel strike → heel strike of one leg without a long gap")
    band = opt.normal_band
    if band == "auto":
        chosen = normal_mod.choose_band(excursion(used, nodes, rec.direction, good))
        band = chosen or "Free"
        messages.append(f"normal band {band}: " + ("nearest in ankle excursion per leg length" if chosen
                                                   else "default (no cycle to choose a band from)"))
    trunk = walker_trunk_tilt(legs)
    normal = normal_mod.curves(band, trunk)
    if np.isfinite(trunk):
        messages.append(f"normal hip flexion: the reference's thigh angle (hip − pelvic tilt) + this "
                        f"walker's mean trunk tilt {trunk:+.1f}° (our hip angle is the thigh against the "
                        "hip→neck line)")
    scores = score(legs, normal)
    counts = {s: int((rec.status == s).sum()) for s in ("ok", "low_confidence", "lost", "missing")}
    quality: dict[str, int | float] = {"frames": len(rec.frame), **counts, "gaps_filled": int(bridged.sum()),
                                       "cycles_used": legs["a"].n_used + legs["b"].n_used,
                                       "cycles_excluded": legs["a"].n_excluded + legs["b"].n_excluded}
    return GaitAnalysis(source, dict(meta), rec.fps, rec.direction, rec.frame, times, rec.status,
                        recorded_nodes, angles, raw, events, legs, parameters, band, normal, scores, quality,
                        messages)


def walker_trunk_tilt(legs: dict[str, LegCycles]) -> float:
    """Mean trunk tilt (degrees) over every used cycle of both legs; NaN without one."""
    curves = [lc.curves["trunk_tilt"] for lc in legs.values() if lc.n_used and "trunk_tilt" in lc.curves]
    return float(np.nanmean(np.concatenate(curves))) if curves else float("nan")


def leg_length(nodes: np.ndarray, leg: str, good: np.ndarray) -> float:
    """Median thigh + shank length (px) of one leg over the good frames."""
    knee, ankle = (7, 9) if leg == "a" else (8, 10)
    n = nodes[good]
    lengths = np.linalg.norm(n[:, knee] - n[:, 6], axis=1) + np.linalg.norm(n[:, ankle] - n[:, knee], axis=1)
    return float(np.nanmedian(lengths)) if len(lengths) else float("nan")


def excursion(used: dict[str, list[Cycle]], nodes: np.ndarray, d: int, good: np.ndarray) -> float:
    """Mean over cycles of the ankle−hip excursion from its most anterior point (just after heel strike:
    events.py times the strike before Zeni's maximum) to its most posterior (toe off), in leg lengths."""
    values = []
    for leg, cycles in used.items():
        s = leg_signal(nodes, leg, d)
        length = leg_length(nodes, leg, good)
        for c in cycles:
            seg = s[c.row0: c.row1 + 1]
            back = int(np.argmin(seg))
            values.append((np.max(seg[: back + 1]) - seg[back]) / length)
    return float(np.mean(values)) if values else float("nan")


def body_height_px(rec: Recording, good: np.ndarray) -> float:
    """Standing height (px) the tracked stick lengths imply (median lengths over the good frames)."""
    from tracker.figure import stick_lengths
    if not good.any():
        return float("nan")
    return body.height_from_lengths(np.nanmedian(stick_lengths(rec.nodes[good]), axis=0))


def scale(rec: Recording, good: np.ndarray, opt: AnalysisOptions, messages: list[str]) -> float | None:
    """Pixels per metre from the options (px_per_m wins over subject_height_m), or None."""
    if opt.px_per_m:
        return opt.px_per_m
    if opt.subject_height_m:
        h = body_height_px(rec, good)
        if np.isfinite(h):
            messages.append(f"scale: tracked body height {h:.1f} px = {opt.subject_height_m:g} m")
            return h / opt.subject_height_m
        messages.append("scale: no tracked frame to measure the body height on; no metric parameters")
    return None
