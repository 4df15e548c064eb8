"""Per-frame rows of Rerun entities held until the next flush, then sent as one chunk per entity.

Logging every component of every frame with `rec.log` costs ~80 µs a call in Python (≈50 calls a frame),
and the batcher cuts a chunk per entity every 200 ms tick, so the number of chunks (and the .rrd's size
and the SDK's memory) grew with the run's wall time. Here each entity's rows wait in plain lists and
`send_columns` writes them as one chunk per entity per flush: the chunk count follows the frame count.
Every chunk costs the FileSink memory until the file is closed (its row in the footer's manifest, which has
columns for every component of the recording, static ones included: 2.4-3.3 KB a chunk of a stickgait .rrd,
`tools/bench_recorders.py --footer-cost`) and ~1 KB of file, so a recorder sends few, large chunks (`nbytes`
tells it which are large) of few components: what is the same in every row is logged once, static.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable
from typing import Any

import cv2
import numpy as np
import pyarrow as pa
import rerun as rr

# rerun ChannelDatatype names of the numpy dtypes logged as images.
CHANNEL = {np.dtype(np.uint8): "U8", np.dtype(np.float16): "F16", np.dtype(np.float32): "F32"}


@functools.lru_cache(maxsize=64)
def _format(h: int, w: int, dtype: np.dtype) -> rr.encodings.ImageFormat:
    return rr.encodings.ImageFormat(width=w, height=h, channel_datatype=CHANNEL[dtype])


def image_format(image: np.ndarray) -> rr.encodings.ImageFormat:
    """The ImageFormat of a one-channel H×W array."""
    h, w = image.shape
    return _format(h, w, image.dtype)


def image_buffer(image: np.ndarray) -> np.ndarray:
    """The bytes of an image as the flat uint8 array Rerun's image buffers take."""
    return np.ascontiguousarray(image).view(np.uint8).ravel()


def byte_rows(rows: list[np.ndarray] | list[bytes], datatype: pa.DataType) -> pa.Array:
    """Rows of bytes as one Arrow list array of `datatype` (one copy; Rerun's own conversion copies each row
    two or three times, which cost more than the rest of the recorder's image work)."""
    flat = [np.frombuffer(r, dtype=np.uint8) if isinstance(r, bytes) else r for r in rows]
    offsets = np.zeros(len(flat) + 1, dtype=np.int32)
    np.cumsum([f.size for f in flat], out=offsets[1:])
    return pa.ListArray.from_arrays(pa.array(offsets), pa.array(np.concatenate(flat)), type=datatype)


class RowBuffer:
    """Image rows of one size written in place, back to back, into one buffer (no per-row array, no
    concatenation when sent): `next_row()` gives the bytes to fill. send_columns takes the buffer without
    copying and holds it until the chunk is written, so the next rows go to a new buffer (`clear()`); a
    spare buffer reused once released (writing into warm pages: −0.17 ms a frame) raised the peak by ~20 MB
    (tools/bench_recorders.py --long), as each entity then holds two resident buffers."""

    def __init__(self, row_bytes: int, rows: int) -> None:
        self.row_bytes, self.rows = row_bytes, 0
        self.data = np.empty(row_bytes * max(1, rows), dtype=np.uint8)

    def next_row(self) -> np.ndarray:
        start, end = self.rows * self.row_bytes, (self.rows + 1) * self.row_bytes
        if end > len(self.data):
            grown = np.empty(2 * len(self.data), dtype=np.uint8)
            grown[:start] = self.data[:start]
            self.data = grown
        self.rows += 1
        return self.data[start:end]

    def __len__(self) -> int:
        return self.rows

    def clear(self) -> None:
        """Forget the rows (after they were sent): the next ones go to a new buffer, never over the sent
        ones (which a sink may still be reading)."""
        self.rows = 0
        self.data = np.empty_like(self.data)

    def column(self) -> pa.Array:
        """The rows as the buffer column Rerun's images take (the buffer itself, not a copy)."""
        offsets = np.arange(self.rows + 1, dtype=np.int32) * np.int32(self.row_bytes)
        return pa.ListArray.from_arrays(pa.array(offsets), pa.array(self.data[:self.rows * self.row_bytes]),
                                        type=rr.components.ImageBufferBatch._ARROW_DATATYPE)


def to_float16(field: np.ndarray, out: np.ndarray) -> None:
    """`field` rounded to float16 into `out` (H×W float16), bit for bit as numpy's astype: OpenCV's
    conversion uses the CPU's F16C instructions, ~20× faster than numpy's (0.23 ms a 256×240 field)."""
    if field.dtype != np.float32 or field.shape != out.shape:  # cv2 would round float64 twice
        out[...] = field
        return
    got = cv2.multiply(field, 1.0, dst=out, dtype=cv2.CV_16F)
    if got is not out and not np.shares_memory(got, out):  # OpenCV reallocated (should not happen)
        out[...] = got


def image_buffers(rows: list[np.ndarray] | RowBuffer) -> pa.Array:
    """The rows' image bytes as the buffer column Rerun's images take."""
    if isinstance(rows, RowBuffer):
        return rows.column()
    return byte_rows([image_buffer(a) for a in rows], rr.components.ImageBufferBatch._ARROW_DATATYPE)


def segmentation_buffer_columns(rows: list[np.ndarray] | RowBuffer) -> Any:
    """Masks of the entity's one static format."""
    return rr.SegmentationImage.columns(buffer=image_buffers(rows))


def depth_columns(rows: list[np.ndarray]) -> Any:
    """Columns of DepthImages (one-channel float arrays); the colormap is logged once, static (a colormap
    per row cost more than the image itself)."""
    return rr.DepthImage.columns(buffer=image_buffers(rows), format=[image_format(a) for a in rows])


def depth_buffer_columns(rows: list[np.ndarray] | RowBuffer) -> Any:
    """DepthImages of the entity's one static format."""
    return rr.DepthImage.columns(buffer=image_buffers(rows))


def jpeg_columns(rows: list[bytes]) -> Any:
    """JPEG blobs; the media type is logged once, static."""
    return rr.EncodedImage.columns(blob=byte_rows(rows, rr.components.BlobBatch._ARROW_DATATYPE))


def scalar_columns(rows: list[float]) -> Any:
    return rr.Scalars.columns(scalars=np.asarray(rows, dtype=np.float64))


def multi_scalar_columns(rows: list[np.ndarray]) -> Any:
    """Rows of several scalars each (one per series of the entity)."""
    return rr.Scalars.columns(scalars=np.stack(rows).astype(np.float64))


def text_log_columns(rows: list[tuple[str, str]]) -> Any:
    return rr.TextLog.columns(text=[t for t, _ in rows], level=[lv for _, lv in rows])


def keypoints_columns(rows: list[np.ndarray]) -> Any:
    """Columns of Points2D figures (n×2 node arrays); class, keypoint ids and radius are logged once."""
    positions = np.concatenate(rows).astype(np.float32)
    return rr.Points2D.columns(positions=positions).partition([len(p) for p in rows])


class PendingColumns:
    """Rows (frame, time, value) per entity; `send(rec)` writes each entity's rows as one chunk."""

    def __init__(self) -> None:
        self._rows: dict[str, tuple[Callable[[list], Any], list[int], list[float], list]] = {}
        self._bytes: dict[str, int] = {}

    def add(self, entity: str, build: Callable[[list], Any], frame: int, time_s: float, value: Any,
            nbytes: int = 0) -> None:
        """Queue one row of `entity`; `build` turns the queued values into its component columns;
        `nbytes` is what the row holds in memory (counted by `nbytes()`)."""
        if entity not in self._rows:
            self._rows[entity] = (build, [], [], [])
            self._bytes[entity] = 0
        _, frames, times, values = self._rows[entity]
        frames.append(frame)
        times.append(time_s)
        values.append(value)
        self._bytes[entity] += nbytes

    def replace_last(self, entity: str, value: Any, nbytes: int = 0) -> None:
        """Put `value` in place of `entity`'s last queued value (one added before it was made), adding its
        `nbytes`."""
        self._rows[entity][3][-1] = value
        self._bytes[entity] += nbytes

    def add_row(self, entity: str, build: Callable[[RowBuffer], Any], frame: int, time_s: float,
                row_bytes: int, max_bytes: int) -> np.ndarray:
        """Queue one image row of `entity` and return its `row_bytes` bytes to fill: the entity's rows lie
        in one RowBuffer (sized for `max_bytes`, what it queues before being sent) given to `build`."""
        if entity not in self._rows or not isinstance(self._rows[entity][3], RowBuffer):
            self._rows[entity] = (build, [], [], RowBuffer(row_bytes, -(-max_bytes // row_bytes)))
            self._bytes[entity] = 0
        _, frames, times, rows = self._rows[entity]
        if rows.row_bytes != row_bytes:
            raise ValueError(f"{entity}: rows of {rows.row_bytes} bytes queued, got one of {row_bytes}")
        frames.append(frame)
        times.append(time_s)
        self._bytes[entity] += row_bytes
        return rows.next_row()

    def nbytes(self, entity: str) -> int:
        """Bytes queued for `entity` (as declared to `add`)."""
        return self._bytes.get(entity, 0)

    def send(self, rec: rr.RecordingStream, entities: Iterable[str] | None = None) -> int:
        """Send the queued rows of `entities` (default: all) on the `frame` and `video_time` timelines,
        one chunk each, then forget them; returns the number of chunks sent."""
        sent = 0
        for entity in self._rows if entities is None else entities:
            build, frames, times, values = self._rows[entity]
            if not frames:
                continue
            indexes = [rr.TimeColumn("frame", sequence=np.asarray(frames, dtype=np.int64)),
                       rr.TimeColumn("video_time", duration=np.asarray(times, dtype=np.float64))]
            rec.send_columns(entity, indexes=indexes, columns=build(values))
            frames.clear()
            times.clear()
            values.clear()
            self._bytes[entity] = 0
            sent += 1
        return sent
