"""The gait-cycle curves of an analysis as Rerun series (mean, mean ± SD per angle per leg, normal band),
and adding them to the run's .rrd (recorders.rerun_cycles does the Rerun work)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from analysis.plots import LEG_COLOURS, NORMAL_COLOUR, split_name
from recorders.rerun_cycles import ROOT, CycleSeries, merge_cycle_series

if TYPE_CHECKING:
    from analysis.gait import GaitAnalysis


def rgb(hex_colour: str) -> tuple[int, int, int]:
    h = hex_colour.lstrip("#")
    return int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16)


def cycle_series(ga: GaitAnalysis) -> list[CycleSeries]:
    """/gait_cycle/<angle>/<leg>/{mean, plus_sd, minus_sd} of every used leg's cycles, and
    /gait_cycle/<angle>/normal/{mean, plus_sd, minus_sd} for the angles with a normal curve."""
    out: list[CycleSeries] = []
    bases: list[str] = []
    for leg, cyc in sorted(ga.cycles.items()):
        if cyc.n_used == 0:
            continue
        colour = rgb(LEG_COLOURS.get(leg, "#333333"))
        for name in cyc.mean:
            base, own = split_name(name)
            if own is not None and own != leg:
                continue
            bases += [base] if base not in bases else []
            m, s = np.asarray(cyc.mean[name], float), np.asarray(cyc.sd[name], float)
            where = f"{ROOT}/{base}/{leg}"
            out += [CycleSeries(f"{where}/mean", m, f"{base} leg {leg} mean", colour, 2.5),
                    CycleSeries(f"{where}/plus_sd", m + s, f"{base} leg {leg} +SD", colour, 1.0),
                    CycleSeries(f"{where}/minus_sd", m - s, f"{base} leg {leg} −SD", colour, 1.0)]
    grey = rgb(NORMAL_COLOUR)
    for base in bases:
        if base not in ga.normal:
            continue
        m, s = (np.asarray(v, float) for v in ga.normal[base])
        where = f"{ROOT}/{base}/normal"
        out += [CycleSeries(f"{where}/mean", m, f"{base} normal mean ({ga.normal_band})", grey, 2.0),
                CycleSeries(f"{where}/plus_sd", m + s, f"{base} normal +SD", grey, 1.0),
                CycleSeries(f"{where}/minus_sd", m - s, f"{base} normal −SD", grey, 1.0)]
    return out


def add_to_rrd(ga: GaitAnalysis, rrd: str | Path) -> int:
    """Merge ga's gait-cycle series into the run's .rrd (replacing earlier ones); returns how many."""
    series = cycle_series(ga)
    merge_cycle_series(rrd, series)
    return len(series)
