"""Per-frame rows of Rerun entities held until the next flush, then sent as one chunk per entity.

Logging every component of every frame with `rec.log` costs ~80 µs a call in Python (≈50 calls a frame),
and the batcher cuts a chunk per entity every 200 ms tick, so the number of chunks (and the .rrd's size
and the SDK's memory) grew with the run's wall time. Here each entity's rows wait in plain lists and
`send_columns` writes them as one chunk per entity per flush: the chunk count follows the frame count.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import rerun as rr

# rerun ChannelDatatype names of the numpy dtypes logged as images.
CHANNEL = {np.dtype(np.uint8): "U8", np.dtype(np.float16): "F16", np.dtype(np.float32): "F32"}


def image_format(image: np.ndarray) -> rr.encodings.ImageFormat:
    """The ImageFormat of a one-channel H×W array."""
    h, w = image.shape
    return rr.encodings.ImageFormat(width=w, height=h, channel_datatype=CHANNEL[image.dtype])


def image_buffer(image: np.ndarray) -> np.ndarray:
    """The bytes of an image as the flat uint8 array Rerun's image buffers take."""
    return np.ascontiguousarray(image).view(np.uint8).ravel()


def segmentation_columns(rows: list[np.ndarray]) -> Any:
    return rr.SegmentationImage.columns(buffer=[image_buffer(a) for a in rows],
                                        format=[image_format(a) for a in rows])


def depth_columns(colormap: str) -> Callable[[list[np.ndarray]], Any]:
    """Columns of DepthImages (one-channel float arrays) shown with `colormap`."""
    def build(rows: list[np.ndarray]) -> Any:
        return rr.DepthImage.columns(buffer=[image_buffer(a) for a in rows],
                                     format=[image_format(a) for a in rows], colormap=[colormap] * len(rows))
    return build


def jpeg_columns(rows: list[bytes]) -> Any:
    return rr.EncodedImage.columns(blob=rows, media_type=["image/jpeg"] * len(rows))


def scalar_columns(rows: list[float]) -> Any:
    return rr.Scalars.columns(scalars=np.asarray(rows, dtype=np.float64))


def text_log_columns(rows: list[tuple[str, str]]) -> Any:
    return rr.TextLog.columns(text=[t for t, _ in rows], level=[lv for _, lv in rows])


def keypoints_columns(class_id: int, radius: float) -> Callable[[list[np.ndarray]], Any]:
    """Columns of Points2D figures (n×2 node arrays) drawn as keypoints of class `class_id`."""
    def build(rows: list[np.ndarray]) -> Any:
        n = [len(p) for p in rows]
        total = sum(n)
        cols = rr.Points2D.columns(positions=np.concatenate(rows).astype(np.float32),
                                   class_ids=np.full(total, class_id, dtype=np.uint16),
                                   keypoint_ids=np.concatenate([np.arange(k, dtype=np.uint16) for k in n]),
                                   radii=np.full(total, radius, dtype=np.float32))
        return cols.partition(n)
    return build


class PendingColumns:
    """Rows (frame, time, value) per entity; `send(rec)` writes each entity's rows as one chunk."""

    def __init__(self) -> None:
        self._rows: dict[str, tuple[Callable[[list], Any], list[int], list[float], list]] = {}

    def add(self, entity: str, build: Callable[[list], Any], frame: int, time_s: float, value: Any) -> None:
        """Queue one row of `entity`; `build` turns the queued values into its component columns."""
        if entity not in self._rows:
            self._rows[entity] = (build, [], [], [])
        _, frames, times, values = self._rows[entity]
        frames.append(frame)
        times.append(time_s)
        values.append(value)

    def send(self, rec: rr.RecordingStream) -> None:
        """Send every queued row on the `frame` and `video_time` timelines, then forget them."""
        for entity, (build, frames, times, values) in self._rows.items():
            if not frames:
                continue
            indexes = [rr.TimeColumn("frame", sequence=np.asarray(frames, dtype=np.int64)),
                       rr.TimeColumn("video_time", duration=np.asarray(times, dtype=np.float64))]
            rec.send_columns(entity, indexes=indexes, columns=build(values))
            frames.clear()
            times.clear()
            values.clear()
