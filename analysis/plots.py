"""The gait report's figures (matplotlib, Agg): angles over the gait cycle against the normal band, angle
time series with events and gaps, and a strip of stick figures over the sequence (the paper's Fig. 8).

Every figure uses the same leg colours (LEG_COLOURS); figures are returned as matplotlib Figures and
written as PNG + SVG by `save_figure`. No pyplot: nothing here touches a display or global state.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch

from tracker.figure import STICKS

if TYPE_CHECKING:
    from analysis.gait import GaitAnalysis

# Okabe-Ito blue / vermillion: distinguishable with every common colour-vision deficiency.
LEG_COLOURS = {"a": "#0072B2", "b": "#D55E00"}
BODY_COLOUR = "#333333"  # head, trunk and anything that belongs to neither leg
NORMAL_COLOUR = "#b0b0b0"
GAP_COLOURS = {"low_confidence": "#f0d264", "lost": "#e07b7b", "missing": "#b8b8e6"}  # status → shade
LEG_NAMES = {"a": "leg a", "b": "leg b"}
# Base angle name → (title, y-axis label). Flexion positive everywhere (tracker/figure.py).
ANGLE_LABELS = {
    "hip_flex": ("Hip flexion", "flexion (+) / extension (−), °"),
    "knee_flex": ("Knee flexion", "flexion (+) / extension (−), °"),
    "trunk_tilt": ("Trunk tilt", "forward (+) / backward (−) lean, °"),
    "shoulder_flex": ("Shoulder flexion", "flexion (+) / extension (−), °"),
    "elbow_flex": ("Elbow flexion", "flexion, °"),
}
ANGLE_ORDER = tuple(ANGLE_LABELS)
ARM_ANGLES = ("shoulder_flex", "elbow_flex")  # per arm (a = nodes 2/4, b = 3/5), shown over its leg's cycles
# Nodes of each leg (tracker/figure.py): a stick is drawn in a leg's colour when its far node is one of them.
LEG_NODES = {"a": (7, 9), "b": (8, 10)}


def split_name(name: str) -> tuple[str, str | None]:
    """'knee_flex_a' → ('knee_flex', 'a'); 'trunk_tilt' → ('trunk_tilt', None)."""
    if name[-2:] in ("_a", "_b"):
        return name[:-2], name[-1]
    return name, None


def angle_groups(names) -> list[tuple[str, list[tuple[str, str | None]]]]:
    """Angle names grouped by base angle in clinical order: [(base, [(name, leg), …]), …]."""
    groups: dict[str, list[tuple[str, str | None]]] = {}
    for name in names:
        base, leg = split_name(name)
        groups.setdefault(base, []).append((name, leg))
    order = sorted(groups, key=lambda b: (ANGLE_ORDER.index(b) if b in ANGLE_ORDER else len(ANGLE_ORDER), b))
    return [(b, sorted(groups[b], key=lambda nl: nl[1] or "")) for b in order]


def title_of(base: str, arms: bool = True) -> str:
    """'Knee flexion'; arm angles say so ('Shoulder flexion (arms a, b)') unless arms=False."""
    title = ANGLE_LABELS.get(base, (base.replace("_", " ").capitalize(), "°"))[0]
    return title + (" (arms a, b)" if arms and base in ARM_ANGLES else "")


def limb_of(base: str, side: str) -> str:
    """'leg a' or, for an arm angle, 'arm a'."""
    return f"{'arm' if base in ARM_ANGLES else 'leg'} {side}"


def ylabel_of(base: str) -> str:
    return ANGLE_LABELS.get(base, ("", "°"))[1]


def grid(n: int, ncols: int, cell: tuple[float, float], extra_h: float = 0.0):
    """A Figure with n axes on a grid of ncols columns, and the axes list (unused cells removed)."""
    ncols = max(1, min(ncols, n))
    nrows = max(1, math.ceil(n / ncols))
    fig = Figure(figsize=(cell[0] * ncols, cell[1] * nrows + extra_h), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax in axes[n:]:
        ax.remove()
    return fig, list(axes[:n])


def cycle_angle_names(ga: GaitAnalysis) -> list[str]:
    """Angles that have gait-cycle curves in at least one leg (all recorded angles when there are none)."""
    names: list[str] = []
    for cyc in ga.cycles.values():
        names += [n for n in cyc.mean if n not in names]
    return names or list(ga.angles)


def cycles_figure(ga: GaitAnalysis) -> Figure:
    """Each angle over the gait cycle: mean ± SD per leg over the normal band (grey), toe-off marked."""
    groups = angle_groups(cycle_angle_names(ga))
    fig, axes = grid(len(groups), 3, (4.3, 3.3), extra_h=0.5)
    pct = np.linspace(0.0, 100.0, 101)
    for ax, (base, members) in zip(axes, groups, strict=True):
        if base in ga.normal:
            mean, sd = (np.asarray(v, dtype=float) for v in ga.normal[base])
            ax.fill_between(pct, mean - sd, mean + sd, color=NORMAL_COLOUR, alpha=0.45, lw=0)
            ax.plot(pct, mean, color="#808080", lw=1, ls="--")
        drawn = False
        for leg, cyc in sorted(ga.cycles.items()):
            # A per-leg angle is drawn from its own leg's cycles; a body angle from each leg's cycles.
            name = next((n for n, lg in members if lg == leg), None)
            name = name or next((n for n, lg in members if lg is None), None)
            if name is None or name not in cyc.mean or cyc.n_used == 0:
                continue
            colour = LEG_COLOURS.get(leg, BODY_COLOUR)
            m, s = np.asarray(cyc.mean[name], float), np.asarray(cyc.sd[name], float)
            ax.fill_between(pct, m - s, m + s, color=colour, alpha=0.18, lw=0)
            ax.plot(pct, m, color=colour, lw=2)
            if np.isfinite(cyc.toe_off_pct):
                ax.axvline(cyc.toe_off_pct, color=colour, lw=1.2, ls=":")
            drawn = True
        if not drawn:
            ax.text(0.5, 0.5, "no complete gait cycle", ha="center", va="center", transform=ax.transAxes,
                    color="#a00000")
        ax.set_title(title_of(base))
        ax.set_xlim(0, 100)
        ax.set_xticks(range(0, 101, 20))
        ax.set_xlabel("gait cycle, % (heel strike → heel strike)")
        ax.set_ylabel(ylabel_of(base))
        ax.grid(alpha=0.3)
    handles = []
    for leg, cyc in sorted(ga.cycles.items()):
        colour = LEG_COLOURS.get(leg, BODY_COLOUR)
        handles.append(Patch(facecolor=colour, alpha=0.5, edgecolor=colour,
                             label=f"{LEG_NAMES.get(leg, leg)}: mean ± SD of {cyc.n_used} "
                             f"cycle{'' if cyc.n_used == 1 else 's'}"))
        to = f"{cyc.toe_off_pct:.0f} %" if np.isfinite(cyc.toe_off_pct) else "none"
        handles.append(Line2D([], [], color=colour, ls=":", lw=1.2,
                              label=f"{LEG_NAMES.get(leg, leg)} toe off ({to})"))
    if ga.normal:
        handles.append(Patch(facecolor=NORMAL_COLOUR, alpha=0.6, label=f"normal mean ± SD "
                             f"(Schwartz 2008, {ga.normal_band})"))
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 3), fontsize=8.5,
               frameon=False)
    return fig


def runs(values: np.ndarray) -> list[tuple[int, int, object]]:
    """Runs of equal values: [(start, stop, value)], stop exclusive."""
    out = []
    start = 0
    for i in range(1, len(values) + 1):
        if i == len(values) or values[i] != values[start]:
            out.append((start, i, values[start]))
            start = i
    return out


def timeseries_figure(ga: GaitAnalysis) -> Figure:
    """Angles over time (recorded thin, cleaned thick) with detected heel strikes / toe offs and the frames
    that were not tracked well shaded."""
    groups = angle_groups(ga.angles)
    fig, axes = grid(len(groups), 1, (10.0, 2.1), extra_h=0.6)
    t = np.asarray(ga.time_s, dtype=float)
    half = 0.5 / ga.fps if ga.fps and np.isfinite(ga.fps) and ga.fps > 0 else 0.0
    status = np.asarray(ga.status).astype(str)
    frame_row = {int(f): i for i, f in enumerate(ga.frame)}
    for ax, (base, members) in zip(axes, groups, strict=True):
        for start, stop, st in runs(status):
            if st in GAP_COLOURS:
                ax.axvspan(t[start] - half, t[stop - 1] + half, color=GAP_COLOURS[st], alpha=0.45, lw=0)
        for name, leg in members:
            colour = LEG_COLOURS.get(leg, BODY_COLOUR)
            if name in ga.raw_angles:
                ax.plot(t, ga.raw_angles[name], color=colour, lw=0.7, alpha=0.35)
            y = np.asarray(ga.angles[name], dtype=float)
            ax.plot(t, y, color=colour, lw=1.6)
            for ev in ga.events if base not in ARM_ANGLES else ():
                if leg is not None and ev.leg != leg or ev.frame not in frame_row:
                    continue
                v = y[frame_row[ev.frame]]
                if np.isfinite(v):  # events in their leg's colour (on a body angle too)
                    c = LEG_COLOURS.get(ev.leg, colour)
                    marker = "v" if ev.kind == "heel_strike" else "^"
                    face = c if ev.kind == "heel_strike" else "white"
                    ax.plot(ev.time_s, v, marker=marker, ms=6, mfc=face, mec=c, mew=1.3, ls="none")
        ax.set_title(title_of(base), loc="left", fontsize=10)
        ax.set_ylabel(ylabel_of(base).replace(" / ", "/\n", 1), fontsize=8)
        ax.grid(alpha=0.3)
        if len(t):
            ax.set_xlim(t[0] - half, t[-1] + half)
    axes[-1].set_xlabel("time, s")
    handles = [Line2D([], [], color=LEG_COLOURS[g], lw=1.6, label=f"leg {g} / arm {g} (cleaned)")
               for g in "ab"]
    handles += [Line2D([], [], color="#777", lw=0.7, alpha=0.6, label="as recorded"),
                Line2D([], [], color="#555", marker="v", ls="none", label="heel strike"),
                Line2D([], [], color="#555", marker="^", mfc="white", ls="none", label="toe off")]
    handles += [Patch(color=c, alpha=0.6, label=s.replace("_", " ") + " frames")
                for s, c in GAP_COLOURS.items()]
    fig.legend(handles=handles, loc="outside lower center", ncols=4, fontsize=8.5, frameon=False)
    return fig


def body_height_px(nodes: np.ndarray) -> float:
    """Median height of the tracked figures (head centre to the lower ankle) in pixels."""
    ok = np.isfinite(nodes).all(axis=(1, 2))
    h = np.max(nodes[ok][:, [9, 10], 1], axis=1) - nodes[ok][:, 0, 1]
    return float(np.median(h)) if len(h) else float("nan")


def strip_frames(n: int, max_figures: int = 16) -> np.ndarray:
    """Row indices of every k-th frame, k chosen so that at most max_figures figures are drawn."""
    k = max(1, math.ceil(n / max_figures))
    return np.arange(0, n, k)


def stick_strip_figure(ga: GaitAnalysis, max_figures: int = 16) -> Figure:
    """Stick figures of every k-th frame side by side, offset along the walking direction (paper, Fig. 8)."""
    nodes = np.asarray(ga.nodes, dtype=float)
    rows = [i for i in strip_frames(len(nodes), max_figures) if np.isfinite(nodes[i]).all()]
    fig = Figure(figsize=(11.0, 3.2), layout="constrained")
    ax = fig.subplots()
    ax.set_axis_off()
    h = body_height_px(nodes) if rows else float("nan")
    if not rows or not np.isfinite(h):
        ax.text(0.5, 0.5, "no tracked figure", ha="center", va="center", transform=ax.transAxes)
        return fig
    step = 0.45 * h  # the stride spans about half the body height: neighbours touch but stay readable
    d = -1 if ga.direction < 0 else 1
    k = rows[1] - rows[0] if len(rows) > 1 else 1
    status = np.asarray(ga.status).astype(str)
    baseline = max(np.max(nodes[i][[9, 10], 1]) for i in rows)  # times on one line under the lowest foot
    for slot, i in enumerate(rows):
        pts = nodes[i].copy()
        pts[:, 0] += d * slot * step - pts[6, 0]
        weak = status[i] != "ok"
        for parent, child in STICKS:
            leg = next((g for g, ns in LEG_NODES.items() if child in ns), None)
            colour = LEG_COLOURS[leg] if leg else BODY_COLOUR
            ax.plot(pts[[parent, child], 0], -pts[[parent, child], 1], color=colour, lw=1.8,
                    ls="--" if weak else "-", solid_capstyle="round")
        r = 0.35 * np.linalg.norm(pts[1] - pts[0])
        ax.add_patch(Circle((pts[0, 0], -pts[0, 1]), r, fill=False, color=BODY_COLOUR, lw=1.5,
                            ls="--" if weak else "-"))
        ax.text(pts[6, 0], -baseline - 0.06 * h, f"{ga.time_s[i]:.2f}", ha="center", va="top", fontsize=7,
                color="#555")
    ax.set_aspect("equal")
    ax.autoscale_view()
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    fig.set_size_inches(11.0, min(6.0, max(2.2, 11.0 * (y1 - y0) / (x1 - x0) + 0.9)))
    every = f"every {k} frames ({k / ga.fps:.2f} s)" if ga.fps else f"every {k} frames"
    ax.set_title(f"fitted figure {every}; time in s under each figure; dashed: low confidence", fontsize=9)
    handles = [Line2D([], [], color=LEG_COLOURS[g], lw=1.8, label=LEG_NAMES[g]) for g in "ab"]
    handles.append(Line2D([], [], color=BODY_COLOUR, lw=1.8, label="head, trunk, arms"))
    fig.legend(handles=handles, loc="outside lower center", fontsize=8, frameon=False, ncols=3)
    return fig


def save_figure(fig: Figure, folder: Path, name: str, dpi: int = 100) -> dict[str, Path]:
    """Write `fig` as <folder>/<name>.png and .svg; returns {'png': path, 'svg': path}."""
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for ext in ("png", "svg"):
        out[ext] = folder / f"{name}.{ext}"
        fig.savefig(out[ext], dpi=dpi, metadata={"Date": None} if ext == "svg" else None)
    return out
