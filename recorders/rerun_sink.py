"""Rerun recorder: every intermediate product of every frame into a .rrd with an analyst's blueprint.

The frame is stored as JPEG and the float fields as float16 (for viewing; the MCAP keeps full precision).
Timelines: `frame` (sequence) and `video_time` (duration). Rows are queued and sent as one chunk per entity
(rerun_columns; images written in place into one buffer per entity and chunk): every `flush_every` frames when
given, else after as much video as is already in the file (1, 2, 4, 8, 16 s…), at most `flush_seconds` (30);
between flushes, an image entity whose queued rows reach `chunk_bytes` (6 MB) is sent on its own, one a frame.
A frame's JPEG, class-id masks and float16 fields are made on an encoder thread (OpenCV and numpy let go of
the GIL) while the caller queues the rest and goes on, e.g. to the MCAP: the flush and size checks of a frame
run when the next frame comes (or at close), after its images are done, so they decide as before.
Every chunk's footer entry stays in memory until close (~3.2 KB, tools/bench_recorders.py --footer-cost), the
one part of the sink's memory that grows with the run (--long: everything else stays flat), so chunks are
few: ~0.09 a frame (10-s flushes and 4 MB image chunks, sent together when full, made 0.17; 6 MB images are
~0.06 a frame, the 25 entities' flushes ~0.03). Measured over 36,000 frames (.rrd alone): resident growth
0.33 → 0.12 KB a frame, the peak +6 MB; one 16-24 MB budget for all image entities (chunks up to ~11 MB)
made 0.06-0.08 chunks a frame with 60-s flushes but raised the peak ~55 MB. The angles are 4 entities of
many series (names.ANGLE_GROUPS). A killed run loses at most half its video, and at most
`flush_seconds` of it (the .mcap, flushed every second, keeps more).
Those footer entries are freed only when their file is closed, so a long run is written as segment files of
`segment_minutes` of video (rrd_segments: `<name>.rrd`, `<name>.part002.rrd`, …) of one recording id, each
with the layout and every static row, closed (footer written, its memory freed) when the next one starts.
Five minutes by default: a segment's footer then holds ~3 MB (0.1 chunk a frame × 3.2 KB × 9,000 frames),
under the noise of the process's resident memory, while an hour of video is 12 files of ~130 MB. Over 72,000
frames (--long 72000 --sinks rrd) the settled resident memory grew 0.79 KB a frame in one file, 0.06 in 8.
"""

from __future__ import annotations

import uuid
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from tracker import figure
from tracker.errors import InputError
from tracker.tracking import FrameResult

from . import names
from .base import Recorder, dumps
from .heap import release_freed_memory
from .rerun_columns import (
    PendingColumns,
    depth_buffer_columns,
    depth_columns,
    image_format,
    jpeg_columns,
    keypoints_columns,
    multi_scalar_columns,
    scalar_columns,
    segmentation_buffer_columns,
    text_log_columns,
    to_float16,
)
from .rrd_segments import first_segment, later_segments, segment_path

PREDICTED_CLASS, FITTED_CLASS, SILHOUETTE_CLASS, SKELETON_CLASS = 1, 2, 3, 4
STICKS = {names.STICK_PREDICTED: (PREDICTED_CLASS, 1.5), names.STICK_FITTED: (FITTED_CLASS, 2.0)}  # radius
PREDICTED_RGB, FITTED_RGB = (255, 200, 0), (0, 220, 255)
# Per angle entity: the series' positions in [fitted, predicted of each of names.ANGLE_NAMES, in order].
ANGLE_INDEX = {g: np.array([2 * names.ANGLE_NAMES.index(n) + names.WHICH.index(w)
                            for n, w in names.angle_series(g)]) for g in names.ANGLE_GROUPS}
FIRST_FLUSH_S = 1.0  # video seconds in the file before the first flush (then the interval doubles)
SEGMENT_MINUTES = 5.0  # video in one .rrd file before the next segment starts (module docstring)


# Limb colours of the gait report (analysis/plots.py): a blue, b orange, the rest dark grey.
LIMB_RGB = {"a": (0, 114, 178), "b": (213, 94, 0)}
BODY_RGB = (90, 90, 90)


def series_colour(angle: str) -> tuple[int, int, int]:
    """An angle's line colour by its limb (name ending _a / _b); fitted and predicted differ in width."""
    return LIMB_RGB.get(angle[-1], BODY_RGB) if angle[-2:-1] == "_" else BODY_RGB


def annotation_context() -> rr.AnnotationContext:
    """Stick figures (keypoints = nodes, connections = sticks) and mask colours, for all of /video."""
    keypoints = [rr.AnnotationInfo(id=i, label=n) for i, n in enumerate(figure.NODE_NAMES)]
    sticks = {"keypoint_annotations": keypoints, "keypoint_connections": figure.STICKS}
    return rr.AnnotationContext([
        # Class 0 is the masks' background: transparent, or it would paint over the frame and the skeleton.
        rr.AnnotationInfo(id=0, label="background", color=(0, 0, 0, 0)),
        rr.ClassDescription(info=rr.AnnotationInfo(id=PREDICTED_CLASS, label="predicted",
                                                   color=PREDICTED_RGB), **sticks),
        rr.ClassDescription(info=rr.AnnotationInfo(id=FITTED_CLASS, label="fitted", color=FITTED_RGB),
                            **sticks),
        rr.AnnotationInfo(id=SILHOUETTE_CLASS, label="silhouette", color=(90, 90, 160, 150)),
        rr.AnnotationInfo(id=SKELETON_CLASS, label="skeleton", color=(230, 30, 30)),  # shows through
    ])


def angle_view(name: str, group: str) -> rrb.TimeSeriesView:
    """The angles of one entity (names.ANGLE_GROUPS), fitted vs predicted (their SeriesLines names and
    widths tell them apart)."""
    return rrb.TimeSeriesView(name=name, origin="/angles", contents=[group])


def blueprint() -> rrb.Blueprint:
    """Frame + sticks, masks, fields and DP tables on the left; angles, status/energy and log on the right.

    One plot per joint (legs a and b, fitted vs predicted: four series), not all ten in one plot, which
    cannot be read. Keypoint labels are off (hovering shows them): eleven labels hide the figure. Every
    view costs ~5 KB at the start of the .rrd (tests/test_recorders.py's 30 % cut of a 16-frame file leaves
    almost no room): views are unnamed where the origin's last part names them."""
    images = rrb.Grid(
        rrb.Spatial2DView(name="frame + sticks", origin="/video", contents=[names.FRAME, "/video/stick/**"],
                          defaults=[rr.Points2D.from_fields(show_labels=False)]),
        rrb.Spatial2DView(name="silhouette + skeleton", origin="/video",
                          contents=[names.SILHOUETTE, names.SKELETON]),
        rrb.Spatial2DView(name="σ", origin=names.SIGMA),
        rrb.Spatial2DView(origin=names.POTENTIAL),
        name="frame, masks, fields",
    )
    dp = rrb.Grid(*(rrb.Spatial2DView(origin=names.dp(i)) for i in range(len(figure.NODE_NAMES))),
                  name="DP cost tables")
    joints = [angle_view("hip flexion", "/angles/hip_flex"), angle_view("knee flexion", "/angles/knee_flex"),
              angle_view("trunk tilt", "/angles/trunk_tilt")]
    track = rrb.TimeSeriesView(name="status / energy", origin="/track")
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Tabs(images, dp),
            rrb.Vertical(*joints, track, rrb.TextLogView(origin=names.LOG), row_shares=[3, 3, 2, 2, 2]),
            column_shares=[3, 2], name="tracking",
        ),
        collapse_panels=True,
    )


def jpeg(frame: np.ndarray, quality: int) -> bytes:
    """JPEG bytes of a gray or BGR uint8 frame."""
    ok, buf = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("the frame could not be JPEG-encoded")
    return buf.tobytes()


class RerunRecorder(Recorder):
    """Logs to `<path>` (.rrd) through its own RecordingStream; `close()` flushes and finishes the file."""

    def __init__(self, path: str | Path, flush_every: int | None = None, flush_seconds: float = 30.0,
                 chunk_bytes: int = 6 << 20, jpeg_quality: int = 90, recording_id: str | None = None,
                 serve: tuple[int, int] | None = None, connect: str | None = None,
                 live_every: int = 3, segment_minutes: float | None = SEGMENT_MINUTES) -> None:
        """flush_every=N: write the file every N frames instead of the doubling schedule capped at
        `flush_seconds` of video; chunk_bytes bounds the rows an image entity queues.
        segment_minutes: video a file holds before the next segment file starts (None: one file however
        long the run); parts of an earlier run of the same name are removed.
        serve=(grpc port, web port): also stream live to a web viewer served on 127.0.0.1;
        connect=URL: also stream to a running viewer (e.g. rerun+http://127.0.0.1:9876/proxy). The live
        stream is a second RecordingStream of the same recording sent every `live_every` frames, so the
        viewer follows the run while the file keeps its few chunks (footer entries held until close)."""
        if (flush_every is not None and flush_every < 1) or live_every < 1:
            raise ValueError(f"flush_every and live_every must be ≥ 1 (rows wait in memory for a flush), "
                             f"got {flush_every}, {live_every}")
        if not flush_seconds > 0 or chunk_bytes < 1:
            raise ValueError(f"flush_seconds and chunk_bytes must be > 0, got {flush_seconds}, {chunk_bytes}")
        if segment_minutes is not None and not segment_minutes > 0:
            raise ValueError(f"segment_minutes must be > 0 (or None: one file), got {segment_minutes}")
        self.path = Path(path)  # the first segment: the run's name
        if first_segment(self.path) != self.path:
            raise InputError(self.path, "a run's name must not end in .partNNN (the name of a later segment)")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for stale in later_segments(self.path):  # this run replaces the earlier one of its name, all of it
            stale.unlink()
        self.paths = [self.path]  # the segment files written so far
        self.segment_minutes = segment_minutes
        self._in_segment = 0  # frames written into the current segment
        self.flush_every = flush_every
        self.flush_seconds = flush_seconds
        self.chunk_bytes = chunk_bytes
        self.fps = 30.0  # until begin() says otherwise: only spaces the flushes
        self._flushed = self._queued = 0  # frames in the file / waiting for the next flush
        self.chunks = 0  # chunks sent so far (each holds a footer entry in memory until close)
        self.jpeg_quality = jpeg_quality
        self.recording_id = recording_id = recording_id or str(uuid.uuid4())
        self._meta_text: str | None = None
        self.rec = self._file_stream(self.path, first=True)
        sinks: list = []
        if serve is not None:
            sinks.append(rr.GrpcServerSink(bind_ip="127.0.0.1", port=serve[0]))
        if connect is not None:
            sinks.append(rr.GrpcSink(connect))
        self.live, self.live_every, self.live_pending = None, live_every, PendingColumns()
        if sinks:
            self.live = rr.RecordingStream("stickgait", recording_id=recording_id)
            self.live.set_log_time_enabled(False)
            self.live.set_sinks(*sinks, default_blueprint=blueprint())
        self._streams = [self.rec] if self.live is None else [self.rec, self.live]
        self.viewer_url = None
        if serve is not None:
            grpc = f"rerun+http://127.0.0.1:{serve[0]}/proxy"
            rr.serve_web_viewer(web_port=serve[1], open_browser=False, connect_to=grpc)
            # '+' in a query string would read as a space
            self.viewer_url = f"http://127.0.0.1:{serve[1]}/?url={grpc.replace('+', '%2B')}"
        self.pending = PendingColumns()
        self._encoder = ThreadPoolExecutor(max_workers=1, thread_name_prefix="rrd-encode")
        self._job: Future | None = None  # the last frame's images being made (JPEG bytes when done)
        self._formats: dict[str, tuple] = {}  # entity → (archetype, shape, dtype) of its images, logged once
        self._last: tuple[int, float] | None = None  # frame and time of the last row written
        self._closed = False
        self._start_text: str | None = None
        for rec in self._streams:
            self._static(rec)

    def _file_stream(self, path: Path, first: bool) -> rr.RecordingStream:
        """A stream of the run's recording into the file `path` (later segments send no recording properties:
        the first file's are the recording's)."""
        rec = rr.RecordingStream("stickgait", recording_id=self.recording_id, send_properties=first)
        rec.set_log_time_enabled(False)
        rec.set_sinks(rr.FileSink(path), default_blueprint=blueprint())
        return rec

    def segment_frames(self) -> int:
        """Frames a segment file holds (0: no limit)."""
        if self.segment_minutes is None:
            return 0
        return max(1, round(self.segment_minutes * 60 * self.fps))

    def _next_segment(self) -> None:
        """Close the current file (footer written, its memory freed) and continue in the next segment, which
        gets the layout, every static row (metadata and image formats included) before any frame."""
        self.flush()
        self.rec.disconnect()
        path = segment_path(self.path, len(self.paths) + 1)
        self.paths.append(path)
        self.rec = self._file_stream(path, first=False)
        self._streams[0] = self.rec
        self._static(self.rec)
        if self._meta_text is not None:
            self.rec.log(names.META, rr.TextDocument(self._meta_text), static=True)
        for entity, (archetype, shape, dtype) in self._formats.items():
            self.rec.log(entity, archetype.from_fields(format=image_format(np.empty(shape, dtype))),
                         static=True)
        self.rec.flush()
        self._in_segment = 0

    def _static(self, rec: rr.RecordingStream) -> None:
        rec.log("/video", annotation_context(), static=True)
        colormaps = {names.SIGMA: "viridis", names.POTENTIAL: "turbo",
                     **{names.dp(k): "inferno" for k in range(len(figure.NODE_NAMES))}}
        for entity, colormap in colormaps.items():
            rec.log(entity, rr.DepthImage.from_fields(colormap=colormap), static=True)
        # What every row would repeat is logged once: each component of a chunk costs footer memory.
        rec.log(names.FRAME, rr.EncodedImage.from_fields(media_type="image/jpeg"), static=True)
        for entity, (cls, radius) in STICKS.items():
            rec.log(entity, rr.Points2D.from_fields(class_ids=[cls], radii=[radius],
                                                    keypoint_ids=np.arange(len(figure.NODE_NAMES))),
                    static=True)
        for group in names.ANGLE_GROUPS:
            series = names.angle_series(group)
            rec.log(group, rr.SeriesLines(names=[f"{n} {w}" for n, w in series],
                                          widths=[2.5 if w == "fitted" else 1.0 for _, w in series],
                                          colors=[series_colour(n) for n, _ in series]), static=True)
        rec.log(names.STATUS, rr.SeriesPoints(names="status (0 ok, 1 low, 2 lost)", marker_sizes=2),
                static=True)
        rec.log(names.ENERGY, rr.SeriesLines(names="energy"), static=True)

    def begin(self, meta: dict[str, Any]) -> None:
        """Store the run metadata as static JSON text at /meta."""
        self._meta_text = dumps(meta)
        for rec in self._streams:
            rec.log(names.META, rr.TextDocument(self._meta_text), static=True)
        if meta.get("fps"):
            self.fps = float(meta["fps"])
        # Logged at the first frame's time: a line without time would be static, and a static row hides
        # every temporal row of its entity in the viewer.
        self._start_text = f"run started: {meta.get('input', '?')}"
        for rec in self._streams:
            rec.flush()  # metadata and layout first in the file, before any frame of a killed run

    def _add(self, entity: str, build, frame: int, time_s: float, value: Any, nbytes: int = 0) -> None:
        """Queue one row for the file and, when live, for the live stream (the same value, not a copy)."""
        self.pending.add(entity, build, frame, time_s, value, nbytes)
        if self.live is not None:
            self.live_pending.add(entity, build, frame, time_s, value)

    def write(self, result: FrameResult, frame: np.ndarray) -> None:
        """Queue every product of one frame (its images made on the encoder thread); the rows go to the file
        as chunks at the flushes (every `flush_every` frames, or the doubling schedule)."""
        self._settle()  # the previous frame's images are done: its flush and size checks
        front, i, t = result.front, result.index, result.time_s
        add = self._add
        if self._in_segment == self.segment_frames() > 0:  # the segment is full and the run goes on
            self._next_segment()
        if self._start_text is not None:
            add(names.LOG, text_log_columns, i, t, (self._start_text, "INFO"))
            self._start_text = None
        add(names.FRAME, jpeg_columns, i, t, b"", 0)  # its JPEG comes from the encoder (_wait)
        masks, fields = [], []
        for entity, mask, cls in ((names.SILHOUETTE, front.silhouette, SILHOUETTE_CLASS),
                                  (names.SKELETON, front.skeleton, SKELETON_CLASS)):
            src = mask.view(np.uint8) if mask.dtype == bool else mask.astype(np.uint8)
            masks.append((src, cls, self._image_row(entity, rr.SegmentationImage, segmentation_buffer_columns,
                                                    i, t, src)))
        potential = front.potential if front.potential is not None else front.potential_squared
        for entity, field in ((names.SIGMA, front.sigma), (names.POTENTIAL, potential)):
            if field is not None:
                row = self._image_row(entity, rr.DepthImage, depth_buffer_columns, i, t, field, np.float16)
                fields.append((field, row))
        self._job = self._encoder.submit(self._encode, frame, masks, fields)
        for k, table in enumerate(result.tables or []):
            add(names.dp(k), depth_columns, i, t, np.asarray(table, dtype=np.float32))
        if result.predicted is not None:
            add(names.STICK_PREDICTED, keypoints_columns, i, t, np.asarray(result.predicted, dtype=float))
        add(names.STICK_FITTED, keypoints_columns, i, t, np.asarray(result.nodes, dtype=float))
        self._angles(result)
        add(names.STATUS, scalar_columns, i, t, float(names.status_code(result.status)))
        add(names.ENERGY, scalar_columns, i, t, float(result.energy))
        level = "INFO" if result.status == "ok" else "WARN"
        text = f"frame {i}: {result.status}, energy {result.energy:.4g}"
        add(names.LOG, text_log_columns, i, t, (text, level))
        self.frames += 1
        self._queued += 1
        self._in_segment += 1
        self._last = (i, t)

    def _encode(self, frame: np.ndarray, masks: list, fields: list) -> bytes:
        """On the encoder thread: the frame's JPEG (returned), the masks as class ids and the fields as
        float16 written into their queued rows."""
        encoded = jpeg(frame, self.jpeg_quality)
        for src, cls, row in masks:
            np.multiply(src, np.uint8(cls), out=row)  # class ids: the annotation context colours them
        for field, row in fields:
            to_float16(field, row)
        return encoded

    def _wait(self) -> bool:
        """Wait for the last frame's images and queue its JPEG; False if nothing was being made."""
        if self._job is None:
            return False
        encoded, self._job = self._job.result(), None
        self.pending.replace_last(names.FRAME, encoded, len(encoded))
        if self.live is not None:
            self.live_pending.replace_last(names.FRAME, encoded)
        return True

    def _settle(self) -> None:
        """The checks after a frame, once its images are done: the live send every `live_every` frames,
        then a flush when due, else the image entity that queued `chunk_bytes` goes out."""
        if not self._wait():
            return
        if self.live is not None and self.frames % self.live_every == 0:
            self.live_pending.send(self.live)  # chunks go out at once: no batcher to wait for
        if self._queued >= self.flush_interval() or self._in_segment == self.segment_frames():
            self.flush()
        else:
            self._send_full()

    def _send_full(self) -> None:
        """Send, of the image entities whose queued rows reach `chunk_bytes`, the one that queued most (one a
        frame: the σ and potential fields, which fill at the same pace, would otherwise go out together and be
        in the sink's hands at once)."""
        full = [e for e in names.IMAGES if self.pending.nbytes(e) >= self.chunk_bytes]
        if full:
            self.chunks += self.pending.send(self.rec, [max(full, key=self.pending.nbytes)])

    def _image_row(self, entity: str, archetype: type, build, i: int, t: float, image: np.ndarray,
                   dtype: type | None = None) -> np.ndarray:
        """The H×W array (of `image`'s shape, in `dtype` or its own) to write frame i's image of `entity`
        into: a row of the entity's queued buffer, whose format is logged once (_one_format); when live, the
        same row is queued for the live stream (sent once filled, at the end of write(); a buffer is never
        reused, see RowBuffer.clear)."""
        dtype = np.dtype(dtype or image.dtype)
        self._one_format(entity, archetype, image.shape, dtype)
        row_bytes = image.size * dtype.itemsize
        # room for chunk_bytes and the rows an entity may queue beyond it while others go first (one a frame)
        room = max(self.chunk_bytes, row_bytes) + len(names.IMAGES) * row_bytes
        row = self.pending.add_row(entity, build, i, t, row_bytes, room)
        row = row.view(dtype).reshape(image.shape)
        if self.live is not None:
            self.live_pending.add(entity, build, i, t, row)
        return row

    def _one_format(self, entity: str, archetype: type, shape: tuple, dtype: np.dtype) -> None:
        """Log the format of `entity`'s images once, static (the frame size is fixed for a run; a static
        value would hide a different per-row one, so a change is refused)."""
        key = (archetype, shape, dtype)
        known = self._formats.setdefault(entity, key)
        if known is key:  # first image: its format goes into the file before any of its rows
            for rec in self._streams:
                rec.log(entity, archetype.from_fields(format=image_format(np.empty(shape, dtype))),
                        static=True)
                rec.flush()
        elif known != key:
            raise ValueError(f"{entity}: image size changed within a run, {known[1]} → {shape}")

    def flush_interval(self) -> int:
        """Frames to queue before the next flush: `flush_every`, or as many as are in the file (at least
        FIRST_FLUSH_S, at most `flush_seconds` of video), so a killed run keeps ≥ half of its frames."""
        if self.flush_every is not None:
            return self.flush_every
        first, cap = (max(1, round(s * self.fps)) for s in (FIRST_FLUSH_S, self.flush_seconds))
        return max(1, min(cap, max(first, self._flushed)))

    def flush(self) -> None:
        """Send the queued rows (one chunk per entity) and wait until they are in the file."""
        self._wait()
        self.chunks += self.pending.send(self.rec)
        self.rec.flush()
        self._flushed += self._queued
        self._queued = 0
        release_freed_memory()

    def _angles(self, result: FrameResult) -> None:
        """One row of every angle entity: its series' values (predicted NaN on a frame without one)."""
        i, t = result.index, result.time_s
        fitted = np.concatenate([result.alpha, result.clinical]).astype(float)
        predicted = np.full(len(names.ANGLE_NAMES), np.nan)
        if result.alpha_predicted is not None:
            ap = np.asarray(result.alpha_predicted, dtype=float)
            predicted = np.concatenate([ap, figure.clinical_angles(ap)])
        both = np.stack([fitted, predicted], axis=1).ravel()  # angle k fitted at 2k, predicted at 2k + 1
        for group, take in ANGLE_INDEX.items():
            self._add(group, multi_scalar_columns, i, t, both[take])

    def close(self) -> None:
        """Flush everything and finish the .rrd (footer included); idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._settle()
        finally:
            self._encoder.shutdown()
        text = f"run finished: {self.frames} frames"
        if self._last is not None:  # at the last frame's time, like every frame's log line
            self._add(names.LOG, text_log_columns, *self._last, (text, "INFO"))
        else:  # no frame: the run's only lines, static is harmless
            for line in filter(None, (self._start_text, text)):
                for rec in self._streams:
                    rec.log(names.LOG, rr.TextLog(line, level="INFO"), static=True)
        self.flush()
        if self.live is not None:
            self.live_pending.send(self.live)
            self.live.flush()
            self.live.disconnect()
        self.rec.disconnect()
