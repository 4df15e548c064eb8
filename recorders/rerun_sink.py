"""Rerun recorder: every intermediate product of every frame into a .rrd with an analyst's blueprint.

The frame is stored as JPEG and the float fields as float16 (for viewing; the MCAP keeps full precision).
Timelines: `frame` (sequence) and `video_time` (duration). Rows are queued and sent every `flush_every`
frames as one chunk per entity (rerun_columns), so a live viewer sees them in steps of that many frames.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from tracker import figure
from tracker.tracking import FrameResult

from . import names
from .base import Recorder, dumps
from .rerun_columns import (
    PendingColumns,
    depth_columns,
    jpeg_columns,
    keypoints_columns,
    scalar_columns,
    segmentation_columns,
    text_log_columns,
)

PREDICTED_CLASS, FITTED_CLASS, SILHOUETTE_CLASS, SKELETON_CLASS = 1, 2, 3, 4
SIGMA_COLUMNS, POTENTIAL_COLUMNS, DP_COLUMNS = (depth_columns(c) for c in ("viridis", "turbo", "inferno"))
PREDICTED_COLUMNS = keypoints_columns(PREDICTED_CLASS, 1.5)
FITTED_COLUMNS = keypoints_columns(FITTED_CLASS, 2.0)
PREDICTED_RGB, FITTED_RGB = (255, 200, 0), (0, 220, 255)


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


def angle_view(name: str, angles: tuple[str, ...]) -> rrb.TimeSeriesView:
    """`angles`, fitted vs predicted (their SeriesLines names and widths tell them apart)."""
    return rrb.TimeSeriesView(name=name, origin="/angles", contents=[f"/angles/{n}/**" for n in angles])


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
    joints = [angle_view("hip flexion", ("hip_flex_a", "hip_flex_b")),
              angle_view("knee flexion", ("knee_flex_a", "knee_flex_b")),
              angle_view("trunk tilt", ("trunk_tilt",))]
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

    def __init__(self, path: str | Path, flush_every: int = 30, jpeg_quality: int = 90,
                 recording_id: str | None = None, serve: tuple[int, int] | None = None,
                 connect: str | None = None) -> None:
        """serve=(grpc port, web port): also stream live to a web viewer served on 127.0.0.1;
        connect=URL: also stream to a running viewer (e.g. rerun+http://127.0.0.1:9876/proxy)."""
        if flush_every < 1:
            raise ValueError(f"flush_every must be ≥ 1 (rows wait in memory for a flush), got {flush_every}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.flush_every = flush_every
        self.jpeg_quality = jpeg_quality
        self.rec = rr.RecordingStream("stickgait", recording_id=recording_id)
        self.rec.set_log_time_enabled(False)
        sinks: list = [rr.FileSink(self.path)]
        if serve is not None:
            sinks.append(rr.GrpcServerSink(bind_ip="127.0.0.1", port=serve[0]))
        if connect is not None:
            sinks.append(rr.GrpcSink(connect))
        self.rec.set_sinks(*sinks, default_blueprint=blueprint())
        self.viewer_url = None
        if serve is not None:
            grpc = f"rerun+http://127.0.0.1:{serve[0]}/proxy"
            rr.serve_web_viewer(web_port=serve[1], open_browser=False, connect_to=grpc)
            self.viewer_url = f"http://127.0.0.1:{serve[1]}/?url={grpc}"
        self.pending = PendingColumns()
        self._last: tuple[int, float] | None = None  # frame and time of the last row written
        self._closed = False
        self._start_text: str | None = None
        self._static()

    def _static(self) -> None:
        rec = self.rec
        rec.log("/video", annotation_context(), static=True)
        for name in names.ANGLE_NAMES:
            colour = series_colour(name)
            rec.log(names.angle(name, "fitted"), rr.SeriesLines(names=f"{name} fitted", widths=2.5,
                                                                 colors=[colour]), static=True)
            rec.log(names.angle(name, "predicted"), rr.SeriesLines(names=f"{name} predicted", widths=1,
                                                                   colors=[colour]), static=True)
        rec.log(names.STATUS, rr.SeriesPoints(names="status (0 ok, 1 low, 2 lost)", marker_sizes=2),
                static=True)
        rec.log(names.ENERGY, rr.SeriesLines(names="energy"), static=True)

    def begin(self, meta: dict[str, Any]) -> None:
        """Store the run metadata as static JSON text at /meta."""
        self.rec.log(names.META, rr.TextDocument(dumps(meta)), static=True)
        # Logged at the first frame's time: a line without time would be static, and a static row hides
        # every temporal row of its entity in the viewer.
        self._start_text = f"run started: {meta.get('input', '?')}"
        self.rec.flush()  # metadata and layout first in the file, before any frame of a killed run

    def write(self, result: FrameResult, frame: np.ndarray) -> None:
        """Queue every product of one frame; every `flush_every` frames they go to the file as chunks."""
        front, i, t = result.front, result.index, result.time_s
        add = self.pending.add
        if self._start_text is not None:
            add(names.LOG, text_log_columns, i, t, (self._start_text, "INFO"))
            self._start_text = None
        add(names.FRAME, jpeg_columns, i, t, jpeg(frame, self.jpeg_quality))
        masks = ((names.SILHOUETTE, front.silhouette, SILHOUETTE_CLASS), (names.SKELETON, front.skeleton,
                                                                           SKELETON_CLASS))
        for entity, mask, cls in masks:
            add(entity, segmentation_columns, i, t, mask.astype(np.uint8) * cls)
        add(names.SIGMA, SIGMA_COLUMNS, i, t, front.sigma.astype(np.float16))
        potential = front.potential if front.potential is not None else front.potential_squared
        if potential is not None:
            add(names.POTENTIAL, POTENTIAL_COLUMNS, i, t, potential.astype(np.float16))
        for k, table in enumerate(result.tables or []):
            add(names.dp(k), DP_COLUMNS, i, t, np.asarray(table, dtype=np.float32))
        if result.predicted is not None:
            add(names.STICK_PREDICTED, PREDICTED_COLUMNS, i, t, np.asarray(result.predicted, dtype=float))
        add(names.STICK_FITTED, FITTED_COLUMNS, i, t, np.asarray(result.nodes, dtype=float))
        self._angles(result)
        add(names.STATUS, scalar_columns, i, t, float(names.status_code(result.status)))
        add(names.ENERGY, scalar_columns, i, t, float(result.energy))
        level = "INFO" if result.status == "ok" else "WARN"
        text = f"frame {i}: {result.status}, energy {result.energy:.4g}"
        add(names.LOG, text_log_columns, i, t, (text, level))
        self.frames += 1
        self._last = (i, t)
        if self.frames % self.flush_every == 0:
            self.flush()

    def flush(self) -> None:
        """Send the queued rows (one chunk per entity) and wait until they are in the file."""
        self.pending.send(self.rec)
        self.rec.flush()

    def _angles(self, result: FrameResult) -> None:
        i, t = result.index, result.time_s
        fitted = np.concatenate([result.alpha, result.clinical]).astype(float)
        for name, v in zip(names.ANGLE_NAMES, fitted.tolist(), strict=True):
            self.pending.add(names.angle(name, "fitted"), scalar_columns, i, t, v)
        if result.alpha_predicted is not None:
            ap = np.asarray(result.alpha_predicted, dtype=float)
            predicted = np.concatenate([ap, figure.clinical_angles(ap)])
            for name, v in zip(names.ANGLE_NAMES, predicted.tolist(), strict=True):
                self.pending.add(names.angle(name, "predicted"), scalar_columns, i, t, v)

    def close(self) -> None:
        """Flush everything and finish the .rrd (footer included); idempotent."""
        if self._closed:
            return
        self._closed = True
        text = f"run finished: {self.frames} frames"
        if self._last is not None:  # at the last frame's time, like every frame's log line
            self.pending.add(names.LOG, text_log_columns, *self._last, (text, "INFO"))
        else:  # no frame: the run's only lines, static is harmless
            for line in filter(None, (self._start_text, text)):
                self.rec.log(names.LOG, rr.TextLog(line, level="INFO"), static=True)
        self.flush()
        self.rec.disconnect()
