"""One reader for every recording format: the per-frame poses table, the run metadata, and any field.

`read_recording` returns the same columns as `poses_csv.read_poses` (figure.POSE_COLUMNS) from a .mcap,
.rrd or .poses.csv. It reads only the small per-frame records, never the images. An MCAP whose writer
was killed (no summary) is read sequentially up to its last complete chunk, a .rrd without its footer up
to its last complete message; a warning says how many frames were recovered. Anything that is not a
readable recording raises InputError.
"""

from __future__ import annotations

import importlib
import json
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from tracker.errors import InputError
from tracker.figure import CLINICAL_NAMES, N_NODES, POSE_COLUMNS, STICK_NAMES

from . import names


class RecoveredWarning(UserWarning):
    """An incomplete recording was read: only the frames before the damage are returned."""


def kind(path: str | Path) -> str:
    """'mcap', 'rrd' or 'csv' from the file name."""
    name = Path(path).name.lower()
    for suffix, k in ((".mcap", "mcap"), (".rrd", "rrd"), (".csv", "csv")):
        if name.endswith(suffix):
            return k
    raise InputError(path, "not a recording (expected .mcap, .rrd or .poses.csv)")


def read_recording(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """(table, meta): table columns as in read_poses ('status' strings, the rest float64)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such recording")
    k = kind(path)
    try:
        if k == "csv":
            return read_csv(path)
        if k == "mcap":
            from .mcap_reader import read_mcap_table
            return in_input_pixels(*read_mcap_table(path))
        from .rrd_reader import read_rrd_table
        return in_input_pixels(*read_rrd_table(path))
    except InputError:
        raise
    except Exception as e:  # noqa: BLE001 - any decoding failure is a damaged file to the user
        raise InputError(path, f"damaged or not a .{k} recording ({type(e).__name__}: {one_line(e)})") from e


def in_input_pixels(table: dict[str, np.ndarray], meta: dict[str, Any]) -> tuple[dict, dict]:
    """The table with its node columns in input pixels: .mcap and .rrd store working pixels (meta 'scale'
    is input / working), the CSV input pixels; converted as the CSV writer does, so all agree exactly."""
    from .poses_csv import input_pixels
    scale = float(meta.get("scale", 1.0) or 1.0)
    out = dict(table)
    for i in range(N_NODES):
        for c in "xy":
            out[f"{c}{i}"] = input_pixels(table[f"{c}{i}"], scale).astype(np.float64)
    return out, meta


def read_field(path: str | Path, name: str, frame: int) -> np.ndarray:
    """One logged image or field of one frame: 'frame' (BGR uint8), 'silhouette'/'skeleton' (bool),
    'sigma'/'potential' (float32; float16 precision from a .rrd), or a DP table '/dp/<node>' (float64)."""
    return read_images(path, name, "field", frame)


def read_fields(path: str | Path, name: str, frames: Iterable[int]) -> dict[int, np.ndarray]:
    """frame → the field `name` (as read_field gives it) for each of `frames` the recording holds, read in
    one pass that decodes only those frames; frames it lacks are absent from the dict."""
    return read_images(path, name, "fields", frames)


def read_images(path: str | Path, name: str, what: str, frames: Any) -> Any:
    """read_<kind>_<what>(path, entity, frames) of mcap_reader / rrd_reader (imported only for its kind);
    a missing, foreign or damaged file is an InputError."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such recording")
    k, entity = kind(path), names.field_name(name)
    if k == "csv":
        raise InputError(path, "a poses table holds no images or fields")
    try:
        reader = importlib.import_module(f".{k}_reader", __package__)
        return getattr(reader, f"read_{k}_{what}")(path, entity, frames)
    except InputError:
        raise
    except Exception as e:  # noqa: BLE001 - any decoding failure is a damaged file to the user
        raise InputError(path, f"damaged or not a .{k} recording ({type(e).__name__}: {one_line(e)})") from e


def one_line(e: BaseException) -> str:
    text = str(e).strip().splitlines()
    return text[0][:200] if text else ""


def read_csv(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """(table, meta) of a poses CSV, every row checked. The writer flushes whole rows, so a last line
    without its line end is a row cut short by a killed run: it is dropped, with a RecoveredWarning."""
    try:
        lines = path.read_bytes().decode("utf-8").splitlines(keepends=True)
    except UnicodeDecodeError as e:
        raise InputError(path, f"damaged or not a poses table (not text at byte {e.start})") from None
    if not lines or lines[0].rstrip("\r\n").split(",") != list(POSE_COLUMNS):
        raise InputError(path, "not a poses table (unexpected header)")
    rows, complete = lines[1:], True
    if rows and not rows[-1].endswith("\n"):
        rows, complete = rows[:-1], False
    from tracker.tracking import STATUSES

    status, values = [], np.empty((len(rows), len(POSE_COLUMNS) - 1))
    for i, line in enumerate(rows):
        fields = line.rstrip("\r\n").split(",")
        try:
            if len(fields) != len(POSE_COLUMNS) or fields[2] not in STATUSES:
                raise ValueError
            values[i] = [float(v) for v in fields[:2] + fields[3:]]
        except ValueError:
            raise InputError(path, f"damaged poses table: line {i + 2} is not a row of "
                                   f"{len(POSE_COLUMNS)} fields with a status and numbers") from None
        status.append(fields[2])
    numeric = [c for c in POSE_COLUMNS if c != "status"]
    table = {c: np.array(status, dtype=str) if c == "status" else values[:, numeric.index(c)]
             for c in POSE_COLUMNS}
    if not complete:
        recovered(path, len(rows), f"its last row was cut at byte {path.stat().st_size}")
    return table, {"complete": complete, "frames_read": len(rows)}


def build_table(frames: np.ndarray, time_s: np.ndarray, status: list[str], energy: np.ndarray,
                nodes: np.ndarray, angles: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The poses table in POSE_COLUMNS order from per-frame arrays (nodes (n, 11, 2))."""
    table: dict[str, np.ndarray] = {"frame": np.asarray(frames, dtype=float),
                                    "time_s": np.asarray(time_s, dtype=float),
                                    "status": np.array(status, dtype=str),
                                    "energy": np.asarray(energy, dtype=float)}
    for i in range(N_NODES):
        table[f"x{i}"] = nodes[:, i, 0].astype(float)
        table[f"y{i}"] = nodes[:, i, 1].astype(float)
    for j, stick in enumerate(STICK_NAMES):
        table[f"alpha{j}"] = np.asarray(angles[stick], dtype=float)
    for c in CLINICAL_NAMES:
        table[c] = np.asarray(angles[c], dtype=float)
    assert tuple(table) == POSE_COLUMNS
    return table


def parse_meta(record: dict[str, str]) -> dict[str, Any]:
    """Metadata values back from their JSON strings."""
    return {k: json.loads(v) for k, v in record.items()}


def recovered(path: Path, frames: int, why: str) -> None:
    """Tell the user an incomplete recording was read."""
    warnings.warn(f"{path}: incomplete recording ({why}); recovered {frames} frames", RecoveredWarning,
                  stacklevel=3)


def recording_files(path: str | Path) -> list[Path]:
    """The files of the recording `path` names: a segmented .rrd's segments in order (given any of them,
    rrd_segments), else the file itself."""
    path = Path(path)
    if kind(path) != "rrd":
        return [path]
    from .rrd_segments import segment_paths

    return segment_paths(path)


__all__ = ["RecoveredWarning", "read_field", "read_fields", "read_recording", "recording_files"]


def list_streams(path: str | Path) -> dict[str, int]:
    """What a recording holds: MCAP topics or Rerun entities with their message/chunk counts (the
    columns for a CSV), read from indexes only."""
    path = Path(path)
    k = kind(path)
    try:
        if k == "csv":
            with open(path) as f:
                return {name: 1 for name in f.readline().strip().split(",")}
        if k == "mcap":
            from mcap.reader import make_reader

            with open(path, "rb") as f:
                summary = make_reader(f).get_summary()
            if summary is None or summary.statistics is None:
                return {}
            counts = summary.statistics.channel_message_counts
            return {ch.topic: counts.get(cid, 0) for cid, ch in sorted(summary.channels.items())}
        from .rrd_reader import open_store
        from .rrd_segments import segment_paths

        out = {}
        for segment in segment_paths(path):  # every file of a segmented run, summed
            store = open_store(segment)
            # A finished file's manifest lists its chunks ("<entity> rows=… static=…"): no chunk is decoded,
            # so damaged image chunks cannot abort the process (rerun's decoder panics on some of them).
            entities = ([line.split(" rows=", 1)[0] for line in store.summary().splitlines()]
                        if hasattr(store, "summary") else [chunk.entity_path for chunk in store.stream()])
            for entity in entities:
                out[entity] = out.get(entity, 0) + 1
        return dict(sorted(out.items()))
    except InputError:
        raise
    except Exception as e:  # noqa: BLE001 - any decoding failure is a damaged file to the user
        raise InputError(path, f"damaged or not a .{k} recording ({type(e).__name__}: {one_line(e)})") from e
