"""Gait-cycle curves into a run's .rrd: series on a `gait_cycle_pct` timeline (0 … 100), merged in place.

The run's file is re-streamed chunk by chunk into a new .rrd with the SAME application and recording id
(so the viewer shows one recording), minus any earlier /gait_cycle data, plus the new series and a
blueprint that adds a gait-cycle tab to the run's layout; the result is checked with `rerun rrd verify`
and replaces the original atomically. (Appending is not possible: `rerun rrd route` concatenates
without a footer, and the readers need the footer; `rerun rrd merge` holds the whole file in memory.)
A run written as segment files (rrd_segments) gets the series in its first file and the new layout in every
file (the viewer keeps one layout per application, whichever file it read last): all are rewritten and
checked before any replaces its original.
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from tracker.errors import InputError

from .rerun_sink import blueprint
from .rrd_reader import open_store
from .rrd_segments import segment_paths

ROOT = "/gait_cycle"
TIMELINE = "gait_cycle_pct"
FLUSH_EVERY = 256  # chunks re-sent between flushes: bounds the memory held by the writer


@dataclass
class CycleSeries:
    """One curve over the gait cycle: entity path under /gait_cycle, 101 values at 0 … 100 %."""

    entity: str
    values: np.ndarray
    label: str
    colour: tuple[int, int, int]
    width: float = 2.0


def cycle_blueprint(series: list[CycleSeries] | None = None) -> rrb.Blueprint:
    """The run's layout (rerun_sink.blueprint) with a gait-cycle tab beside it: one plot per angle
    (/gait_cycle/<angle>/…: both legs' mean ± SD and the normal band), as in the report."""
    angles = list(dict.fromkeys(s.entity[len(ROOT) + 1:].split("/")[0] for s in series or []))
    views = [rrb.TimeSeriesView(name=a, origin=ROOT, contents=f"{ROOT}/{a}/**") for a in angles] or [
        rrb.TimeSeriesView(name="gait cycle", origin=ROOT)]
    tab = rrb.Grid(*views, name=f"gait cycle (pick timeline {TIMELINE} below)")
    return rrb.Blueprint(rrb.Tabs(blueprint().root_container, tab, name="stickgait"), collapse_panels=True)


def log_series(rec: rr.RecordingStream, series: list[CycleSeries]) -> None:
    pct = np.arange(101)
    for s in series:
        values = np.asarray(s.values, dtype=float)
        if values.shape != (101,):
            raise ValueError(f"{s.entity}: 101 values expected, got shape {values.shape}")
        rec.log(s.entity, rr.SeriesLines(names=s.label, colors=[s.colour], widths=s.width), static=True)
        rec.send_columns(s.entity, indexes=[rr.TimeColumn(TIMELINE, sequence=pct)],
                         columns=rr.Scalars.columns(scalars=values))


def rerun_cli() -> str:
    """The `rerun` binary shipped in the rerun-sdk wheel."""
    here = Path(sys.executable).with_name("rerun")
    return str(here) if here.exists() else "rerun"


def verify(path: Path) -> None:
    """`rerun rrd verify` on path; a failure is an InputError with the tool's last line."""
    done = subprocess.run([rerun_cli(), "rrd", "verify", str(path)], capture_output=True, text=True)
    if done.returncode != 0:
        lines = (done.stderr or done.stdout).strip().splitlines()
        raise InputError(path, f"rerun rrd verify failed: {lines[-1] if lines else done.returncode}")


def merge_cycle_series(rrd: str | Path, series: list[CycleSeries]) -> None:
    """Replace `rrd` (every file of its run) by itself plus `series` (earlier /gait_cycle data dropped), same
    recording id."""
    paths = segment_paths(rrd)
    for path in paths:
        verify(path)  # in its own process: a damaged chunk can make rerun's decoder panic, not raise
    layout = cycle_blueprint(series)
    rewritten: list[Path] = []
    try:
        for k, path in enumerate(paths):
            rewritten.append(path.with_name(f".{path.name}.{os.getpid()}.tmp"))
            rewrite(path, rewritten[-1], layout, series if k == 0 else [])
        for tmp, path in zip(rewritten, paths, strict=True):
            os.replace(tmp, path)
    finally:
        for tmp in rewritten:
            tmp.unlink(missing_ok=True)


def rewrite(rrd: Path, tmp: Path, layout: rrb.Blueprint, series: list[CycleSeries]) -> None:
    """`rrd` re-streamed into `tmp` (same application and recording id) with `layout`, without earlier
    /gait_cycle data, plus `series`; checked with `rerun rrd verify`."""
    store = open_store(rrd)  # InputError for a file without footer
    entries = RrdReader(rrd).recordings()
    if not entries:
        raise InputError(rrd, "no recording in this .rrd")
    entry = entries[0]
    rec = rr.RecordingStream(entry.application_id, recording_id=entry.recording_id, send_properties=False)
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    rec.save(tmp, default_blueprint=layout)
    for k, chunk in enumerate(store.stream().filter(content=["/**", f"-{ROOT}/**"])):
        rec.send_chunks(chunk)
        if k % FLUSH_EVERY == FLUSH_EVERY - 1:
            rec.flush()
    log_series(rec, series)
    rec.flush()
    rec.disconnect()
    del store
    verify(tmp)


def read_cycle_series(rrd: str | Path) -> dict[str, np.ndarray]:
    """entity → the 101 values logged on gait_cycle_pct (NaN where a percent has none), from every file of
    the run."""
    out: dict[str, np.ndarray] = {}
    chunks = (ch for path in segment_paths(rrd) for ch in open_store(path).stream().filter(
        content=f"{ROOT}/**", is_static=False))
    for ch in chunks:
        batch = ch.to_record_batch()
        if TIMELINE not in batch.column_names or "Scalars:scalars" not in batch.column_names:
            continue
        values = out.setdefault(ch.entity_path, np.full(101, np.nan))
        pct = batch.column(TIMELINE).cast(pa.int64()).to_numpy()
        for p, v in zip(pct, batch.column("Scalars:scalars").to_pylist(), strict=True):
            values[int(p)] = np.nan if not v else float(v[0])
    return out
