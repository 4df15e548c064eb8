"""Reading stickgait .rrd files: the poses table from the angle/track/stick entities, and fields.

Chunks are filtered by entity before anything is collected, so images are never decoded for the table.
A .rrd without its footer (the writer was killed) is read up to its last complete message; a warning says
how many frames were recovered (readers.RecoveredWarning). A run written as segment files (rrd_segments) is
read whole from any of its files: the tables concatenated in frame order, a field from the file holding it.
"""

from __future__ import annotations

import json
import struct
import tempfile
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pyarrow as pa
from rerun.chunk import RrdReader

from tracker.errors import InputError
from tracker.tracking import STATUSES

from . import names
from .readers import build_table, recovered
from .rrd_segments import segment_paths

# rerun.datatypes.ChannelDatatype codes of the image formats stickgait logs.
CHANNEL_DTYPES = {6: np.uint8, 33: np.float16, 34: np.float32, 35: np.float64}


MAGIC = b"RRF2"
FILE_HEADER = 12  # magic, version, options
MESSAGE_HEADER = struct.Struct("<QQ")  # kind (0 = end of stream), payload length
END = 0


def complete_prefix(path: Path) -> tuple[int, int, str]:
    """(bytes, messages) of the complete messages at the start of a .rrd stream, and what followed them.

    A .rrd is a file header and a stream of messages (each a kind and a length, then the payload) ended
    by an end-of-stream message and the footer; a killed writer leaves a stream cut anywhere."""
    size = path.stat().st_size
    with open(path, "rb") as f:
        if f.read(len(MAGIC)) != MAGIC or size < FILE_HEADER:
            raise InputError(path, "not a .rrd recording (no RRF2 header)")
        offset, count = FILE_HEADER, 0
        f.seek(offset)
        while offset < size:
            header = f.read(MESSAGE_HEADER.size)
            if len(header) < MESSAGE_HEADER.size:
                return offset, count, f"cut inside a message header at byte {offset}"
            kind, length = MESSAGE_HEADER.unpack(header)
            if kind == END:
                return offset, count, "end of stream"
            if offset + MESSAGE_HEADER.size + length > size:
                end = offset + MESSAGE_HEADER.size + length
                return offset, count, f"message {count + 1} cut at byte {size} of {end}"
            offset += MESSAGE_HEADER.size + length
            count += 1
            f.seek(offset)
    return offset, count, "no end-of-stream message"


class RecoveredRrd:
    """The complete messages of a .rrd without its footer, copied to a temporary file and streamed.

    RrdReader.store() needs the footer, and RrdReader.stream() refuses a file whose last message is cut;
    a copy of the messages before the cut streams fine (a file cut between messages is streamed as it
    is). The copy lives as long as this object."""

    def __init__(self, path: Path) -> None:
        end, self.messages, why = complete_prefix(path)
        self.problem = f"no footer; {self.messages} complete messages, {why}"
        self._copy = None
        if end < path.stat().st_size:
            self._copy = tempfile.NamedTemporaryFile(suffix=".rrd")  # noqa: SIM115 - deleted with this object
            self._copy_prefix(path, end)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "no footer/manifest": known, and said by `problem`
            self.reader = RrdReader(self._copy.name if self._copy is not None else path)

    def _copy_prefix(self, path: Path, end: int) -> None:
        with open(path, "rb") as f:
            remaining = end
            while remaining:
                block = f.read(min(remaining, 1 << 24))
                if not block:
                    break
                self._copy.write(block)
                remaining -= len(block)
        self._copy.flush()

    def stream(self):
        """The recording's chunks in file order (filter before collecting)."""
        return self.reader.stream()


def open_rrd(path: Path):
    """The recording store of a finished .rrd (index only), or a RecoveredRrd of one without footer."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        reader = RrdReader(path)
    if any("no footer" in str(w.message) for w in caught):
        return RecoveredRrd(path)
    return reader.store()


def open_store(path: Path):
    """The recording store of a finished .rrd (index only); a file without its footer is an InputError
    (open_rrd reads what a killed run left)."""
    store = open_rrd(path)
    if isinstance(store, RecoveredRrd):
        raise InputError(path, "incomplete .rrd (no footer: the writer did not finish)")
    return store


def entity_columns(store, content: str | list[str], component: str) -> dict[str, dict[str, np.ndarray]]:
    """Per entity: 'frame', 'time_ns' and the component column (a pyarrow array), sorted by frame."""
    parts: dict[str, list[pa.RecordBatch]] = {}
    for ch in store.stream().filter(content=content, is_static=False):
        batch = ch.to_record_batch()
        if component in batch.column_names:
            parts.setdefault(ch.entity_path, []).append(batch)
    out = {}
    for entity, batches in parts.items():
        frame = np.concatenate([b.column("frame").to_numpy() for b in batches])
        time_ns = np.concatenate([b.column("video_time").cast(pa.int64()).to_numpy() for b in batches])
        values = pa.concat_arrays([b.column(component) for b in batches])
        order = pa.array(np.argsort(frame, kind="stable"))
        out[entity] = {"frame": frame[order], "time_ns": time_ns[order], "values": values.take(order)}
    return out


def scalars(cols: dict[str, np.ndarray], series: int = 0) -> dict[int, float]:
    """frame → the scalar logged for it (of the entity's `series`-th series)."""
    vals = cols["values"].to_pylist()
    return {int(f): float("nan") if v is None or len(v) <= series or v[series] is None else float(v[series])
            for f, v in zip(cols["frame"], vals, strict=True)}


def fitted_angles(series: dict[str, dict[str, np.ndarray]]) -> dict[str, dict[int, float]]:
    """angle → frame → its fitted value, from the angle entities (names.ANGLE_GROUPS) or, in a file
    written before them, from /angles/<name>/fitted; angles the file lacks are absent."""
    out = {}
    for name in names.ANGLE_NAMES:
        group, legacy = names.angle_group(name), names.angle(name, "fitted")
        if group in series:
            out[name] = scalars(series[group], names.angle_series(group).index((name, "fitted")))
        elif legacy in series:
            out[name] = scalars(series[legacy])
    return out


def read_rrd_table(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The poses table and run metadata of a .rrd: of the whole run when it is one of several segments
    (frames in order; incomplete if a segment is, e.g. the last one of a killed run)."""
    tables, meta, problems, segments = [], None, [], []
    paths = segment_paths(path)
    for k, segment in enumerate(paths):
        try:
            table, seg_meta, problem = segment_table(segment)
        except InputError:
            if k == 0 or not killed(segment):
                raise
            table, seg_meta, problem = None, {}, f"{segment.name}: no complete frame"  # killed as it began
        tables += [table] if table is not None else []
        meta = seg_meta if meta is None else meta
        problems += [problem] if problem else []
        f = table["frame"].astype(int).tolist() if table is not None else []
        segments.append({"file": segment.name, "bytes": segment.stat().st_size, "frames": len(f),
                         "first_frame": f[0] if f else None, "last_frame": f[-1] if f else None,
                         "complete": problem is None})
    table = {c: np.concatenate([t[c] for t in tables]) for c in tables[0]} if len(tables) > 1 else tables[0]
    order = np.argsort(table["frame"], kind="stable")
    if (np.diff(order) != 1).any():
        table = {c: v[order] for c, v in table.items()}
    meta["complete"] = not problems
    meta["frames_read"] = len(table["frame"])
    if len(paths) > 1:
        meta["segments"] = segments  # the files of the run, for `stickgait inspect`
    if problems:
        recovered(path, len(table["frame"]), "; ".join(problems))
    return table, meta


def killed(path: Path) -> bool:
    """Whether a .rrd file is one a killed writer left (no footer; maybe not even a whole first message)."""
    try:
        return isinstance(open_rrd(path), RecoveredRrd)
    except InputError:
        return path.stat().st_size < FILE_HEADER
    except (RuntimeError, ValueError):
        return False


def segment_table(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any], str | None]:
    """(table, metadata, None or what is incomplete) of one .rrd file."""
    store = open_rrd(path)
    complete = not isinstance(store, RecoveredRrd)
    meta: dict[str, Any] = {}
    for ch in store.stream().filter(content=names.META, is_static=True):
        batch = ch.to_record_batch()
        if "TextDocument:text" in batch.column_names:
            meta = json.loads(batch.column("TextDocument:text").to_pylist()[-1][-1])
    legacy = [names.angle(n, "fitted") for n in names.ANGLE_NAMES]
    series = entity_columns(store, [names.STATUS, names.ENERGY, *names.ANGLE_GROUPS, *legacy],
                            "Scalars:scalars")
    sticks = entity_columns(store, names.STICK_FITTED, "Points2D:positions").get(names.STICK_FITTED)
    if sticks is None or names.STATUS not in series:
        if not complete:
            raise InputError(path, f"damaged recording: no complete frame ({store.problem})")
        raise InputError(path, "not a stickgait recording (no fitted figure or status)")
    per = {e: scalars(series[e]) for e in (names.STATUS, names.ENERGY) if e in series}
    per.update(fitted_angles(series))
    frames = [int(f) for f in sticks["frame"] if all(int(f) in per.get(e, {}) for e in
                                                     (names.STATUS, names.ENERGY, *names.ANGLE_NAMES))]
    keep = np.isin(sticks["frame"], frames)
    positions = sticks["values"].filter(pa.array(keep)).to_pylist()
    nodes = np.array([[p if p is not None else (np.nan, np.nan) for p in row] for row in positions],
                     dtype=float).reshape(-1, 11, 2)
    status = [STATUSES[int(per[names.STATUS][f])] for f in frames]
    table = build_table(np.array(frames), sticks["time_ns"][keep] / 1e9, status,
                        np.array([per[names.ENERGY][f] for f in frames]), nodes,
                        {n: np.array([per[n][f] for f in frames]) for n in names.ANGLE_NAMES})
    return table, meta, None if complete else f"{path.name}: {store.problem}"


def segment_frame_range(store) -> tuple[int, int] | None:
    """(first, last) frame of one file's /track/status rows (a few small chunks), None if it has none."""
    chunks = store.stream().filter(content=names.STATUS, is_static=False)
    spans = [(int(f.min()), int(f.max())) for ch in chunks
             if len(f := ch.to_record_batch().column("frame").to_numpy())]
    return (min(a for a, _ in spans), max(b for _, b in spans)) if spans else None


def stores_holding(path: Path, frames: set[int]):
    """(store, that file's frames among `frames`) of each file of the run holding any of them, in order."""
    paths = segment_paths(path)
    for segment in paths:
        store = open_rrd(segment)
        span = segment_frame_range(store) if len(paths) > 1 else None
        if len(paths) == 1 or span is None:
            yield store, set(frames)
            continue
        inside = {f for f in frames if span[0] <= f <= span[1]}
        if inside:
            yield store, inside


def static_formats(store, entity: str) -> dict[str, dict]:
    """The image formats logged once, static, for `entity` (images of one size all run carry no format
    column), by archetype column name ('SegmentationImage:format', …)."""
    out = {}
    for ch in store.stream().filter(content=entity, is_static=True):
        batch = ch.to_record_batch()
        for name in batch.column_names:
            if name.endswith("Image:format"):
                out[name] = batch.column(name)[batch.num_rows - 1].as_py()[0]
    return out


def read_rrd_field(path: Path, entity: str, frame: int) -> np.ndarray:
    """One logged image of frame `frame`: JPEG frame (BGR), mask (bool), field / DP table (as logged)."""
    got = read_rrd_fields(path, entity, [frame])
    if frame not in got:
        raise InputError(path, f"no {entity} at frame {frame}")
    return got[frame]


def read_rrd_fields(path: Path, entity: str, frames: Iterable[int]) -> dict[int, np.ndarray]:
    """frame → logged image of `entity` for each of `frames` the file holds: one pass over that entity's
    chunks only (stopping once all are found), decoding only the wanted rows (as read_rrd_field would)."""
    wanted, out = {int(f) for f in frames}, {}
    if not wanted:
        return out
    for store, here in stores_holding(path, wanted):
        formats, found = static_formats(store, entity), {}
        for ch in store.stream().filter(content=entity, is_static=False):
            batch = ch.to_record_batch()
            column = batch.column("frame").to_numpy()
            for frame in sorted((here - found.keys()) & set(column.tolist())):
                image = decode_row(batch, int(np.flatnonzero(column == frame)[-1]), formats)
                if image is not None:
                    found[frame] = image
            if len(found) == len(here):
                break
        out.update(found)
        if len(out) == len(wanted):
            break
    return {k: out[k] for k in sorted(out)}


def decode_row(batch: pa.RecordBatch, row: int, formats: dict[str, dict] | None = None) -> np.ndarray | None:
    """The image in row `row` of an image entity's chunk (None if the chunk holds no image column); its
    format from the chunk, else from the entity's static `formats` (static_formats)."""
    cols = batch.column_names
    if "EncodedImage:blob" in cols:
        blob = np.array(batch.column("EncodedImage:blob")[row].as_py()[0], dtype=np.uint8)
        return cv2.imdecode(blob, cv2.IMREAD_UNCHANGED)
    for arch in ("SegmentationImage", "DepthImage"):
        if f"{arch}:buffer" in cols:
            name = f"{arch}:format"
            fmt = batch.column(name)[row].as_py()[0] if name in cols else (formats or {}).get(name)
            if fmt is None:
                return None
            buf = np.array(batch.column(f"{arch}:buffer")[row].as_py()[0], dtype=np.uint8)
            image = buf.view(CHANNEL_DTYPES[fmt["channel_datatype"]]).reshape(fmt["height"], fmt["width"])
            return image > 0 if arch == "SegmentationImage" else image
    return None
