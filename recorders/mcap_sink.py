"""MCAP recorder: the archive of a run, Foxglove-readable, at full precision.

Images use Foxglove's well-known protobuf schemas (frame RawImage bgr8, or CompressedImage PNG/JPEG; masks
mono8 and fields 32FC1 RawImage, sticks ImageAnnotations, log Log); figure, angles, status, energy and DP
tables are JSON channels carrying `frame`. log_time = start + frame·1e9/fps, sequence = frame. zstd chunks,
built in place (mcap_writer.ChunkWriter: images copied straight into the chunk, on a worker thread while
the frame's records go in, their protobuf bytes put together around them; the stick annotations' bytes
made in one numpy pass; zstd level 2, each full chunk compressed on a worker thread while the next fills);
separate_images=True puts the images in chunks of their own. The writer's chunk indexes (for the summary
written at close) wait in a temporary file: memory stays flat (but for the second chunk buffer the
background compression needs, ~10 MB).
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import orjson
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.Point2_pb2 import Point2
from foxglove_schemas_protobuf.PointsAnnotation_pb2 import PointsAnnotation
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from google.protobuf.timestamp_pb2 import Timestamp
from mcap.data_stream import RecordBuilder
from mcap.records import ChunkIndex
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import Writer
from mcap_protobuf.schema import register_schema

from tracker import figure
from tracker.tracking import FrameResult

from . import names
from .base import Recorder, dumps, floats, jsonable, number
from .heap import release_freed_memory
from .mcap_writer import ChunkWriter, Payload, ProtoBytesField, varint

CAMERA = "camera"  # frame_id of every image and annotation
FRAME_FORMATS = ("raw", "png", "jpeg")
STICK_COLOURS = {names.STICK_PREDICTED: (1.0, 0.78, 0.0), names.STICK_FITTED: (0.0, 0.86, 1.0)}
ANGLE_TOPICS = [f"/angles/{name}" for name in names.ANGLE_NAMES]
DP_TOPICS = [names.dp(k) for k in range(len(figure.NODE_NAMES))]
JSON_SCHEMAS: dict[str, dict[str, Any]] = {
    "stickgait.Figure": {"frame": "integer", "time_s": "number", "direction": "integer",
                         "nodes": "array", "predicted": ["array", "null"], "vector": "array",
                         "lengths": ["array", "null"]},
    "stickgait.Angle": {"frame": "integer", "time_s": "number", "fitted": ["number", "null"],
                        "predicted": ["number", "null"]},
    "stickgait.Status": {"frame": "integer", "time_s": "number", "status": "string",
                         "code": "integer", "head_score": ["number", "null"], "flags": "object"},
    "stickgait.Energy": {"frame": "integer", "time_s": "number", "energy": ["number", "null"],
                         "stick_energy": "array"},
    "stickgait.DPTable": {"frame": "integer", "time_s": "number", "origin": "array", "step": "number",
                          "shape": "array", "table_shape": "array", "table": "array"},
}


def json_schema(name: str) -> bytes:
    """A JSON schema with the given properties (all required)."""
    props = JSON_SCHEMAS[name]
    schema = {"title": name, "type": "object", "required": list(props),
              "properties": {k: {"type": t} for k, t in props.items()}}
    return json.dumps(schema).encode()


def exact(a: np.ndarray) -> list[float | str]:
    """Flattened values as JSON numbers, non-finite ones as the strings "inf", "-inf", "nan" (exact)."""
    a = np.asarray(a, dtype=float).ravel()
    values = a.tolist()
    for k in np.flatnonzero(~np.isfinite(a)).tolist():
        values[k] = str(values[k])  # a Python float's str, as numpy's: "inf", "-inf", "nan"
    return values


def f64(a: np.ndarray | None) -> np.ndarray | None:
    """A float array as a flat float64 array for orjson, which writes it as base.floats would: the same
    shortest numbers, NaN / inf as null (~5× faster than a list of Python floats)."""
    return None if a is None else np.ascontiguousarray(a, dtype=np.float64).ravel()


def stamp(ns: int) -> Timestamp:
    return Timestamp(seconds=ns // 1_000_000_000, nanos=ns % 1_000_000_000)


def raw_image(ns: int, image: np.ndarray, encoding: str) -> RawImage:
    """RawImage of a mono8 (uint8 H×W), bgr8 (uint8 H×W×3) or 32FC1 (float32 H×W, little-endian) array."""
    data = np.ascontiguousarray(image, dtype="<f4" if encoding == "32FC1" else np.uint8)
    h, w = data.shape[:2]
    return RawImage(timestamp=stamp(ns), frame_id=CAMERA, width=w, height=h, encoding=encoding,
                    step=data.strides[0], data=data.tobytes())


RAW_BYTES = {"mono8": 1, "bgr8": 3, "32FC1": 4}  # bytes per pixel
RAW_DATA_FIELD = RawImage.DESCRIPTOR.fields_by_name["data"].number
RAW_TAIL = RawImage(frame_id=CAMERA).SerializeToString()  # frame_id is numbered after data


def raw_image_payload(ns: int, image: np.ndarray, encoding: str, mask: bool = False) -> ProtoBytesField:
    """The bytes raw_image(ns, image, encoding) serializes to (the same bytes), with the pixels copied
    straight into the MCAP chunk; mask=True writes a bool (or 0/1) mask as mono8 0/255 on the way."""
    h, w = image.shape[:2]
    step = w * RAW_BYTES[encoding]
    head = RawImage(timestamp=stamp(ns), width=w, height=h, encoding=encoding, step=step).SerializeToString()
    if mask:
        src = image.view(np.uint8) if image.dtype == bool else image.astype(np.uint8)
        def fill(out: np.ndarray) -> None:
            np.multiply(src.reshape(-1), np.uint8(255), out=out)
    else:
        def fill(out: np.ndarray) -> None:
            data = np.ascontiguousarray(image, dtype="<f4" if encoding == "32FC1" else np.uint8)
            out[:] = data.reshape(-1).view(np.uint8)
    return ProtoBytesField(head, RAW_DATA_FIELD, h * step, fill, RAW_TAIL)


def stick_annotations(ns: int, nodes: np.ndarray, colour: tuple[float, float, float]) -> ImageAnnotations:
    """The stick figure as points (nodes) and a line list (sticks); empty when the figure is NaN."""
    if nodes is None or not np.all(np.isfinite(nodes)):
        return ImageAnnotations()
    c = Color(r=colour[0], g=colour[1], b=colour[2], a=1.0)
    pts = [Point2(x=float(x), y=float(y)) for x, y in nodes]
    seg = [pts[i] for pair in figure.STICKS for i in pair]
    return ImageAnnotations(points=[
        PointsAnnotation(timestamp=stamp(ns), type=PointsAnnotation.LINE_LIST, points=seg,
                         outline_color=c, thickness=2.0),
        PointsAnnotation(timestamp=stamp(ns), type=PointsAnnotation.POINTS, points=pts,
                         outline_color=c, fill_color=c, thickness=4.0),
    ])


# foxglove.Point2 {x = 1, y = 2} as the element of a repeated field 3 (PointsAnnotation.points): tag, length,
# then both doubles with their tags (little-endian, as protobuf writes them).
POINT_FIELDS = np.dtype([("tag", "u1"), ("len", "u1"), ("x_tag", "u1"), ("x", "<f8"), ("y_tag", "u1"),
                         ("y", "<f8")])
STICK_ENDS = np.asarray(figure.STICKS).ravel()  # the line list's points: both ends of every stick


def encoded_points(points: np.ndarray) -> bytes:
    """PointsAnnotation's `points` field of an n×2 array, encoded in one go (as protobuf encodes it)."""
    out = np.empty(len(points), dtype=POINT_FIELDS)
    out["tag"], out["len"], out["x_tag"], out["y_tag"] = 3 << 3 | 2, POINT_FIELDS.itemsize - 2, 0x09, 0x11
    out["x"], out["y"] = points[:, 0], points[:, 1]
    return out.tobytes()


class StickAnnotationBytes:
    """stick_annotations(ns, nodes, colour).SerializeToString(), built from bytes: the colour and thickness
    fields are serialized once, the points in one numpy pass (~10× faster than 31 Point2 objects). The
    same bytes, but for a coordinate of exactly 0.0, which protobuf leaves out (the same message)."""

    def __init__(self, colour: tuple[float, float, float]) -> None:
        c = Color(r=colour[0], g=colour[1], b=colour[2], a=1.0)
        self.tails = (PointsAnnotation(outline_color=c, thickness=2.0).SerializeToString(),
                      PointsAnnotation(outline_color=c, fill_color=c, thickness=4.0).SerializeToString())

    def __call__(self, ns: int, nodes: np.ndarray | None) -> bytes:
        if nodes is None or not np.all(np.isfinite(nodes)):
            return b""
        nodes = np.asarray(nodes, dtype=float)
        out = []
        for kind, points, tail in ((PointsAnnotation.LINE_LIST, nodes[STICK_ENDS], self.tails[0]),
                                   (PointsAnnotation.POINTS, nodes, self.tails[1])):
            head = PointsAnnotation(timestamp=stamp(ns), type=kind).SerializeToString()
            body = head + encoded_points(points) + tail
            out.append(b"\x12" + varint(len(body)) + body)  # ImageAnnotations.points (field 2)
        return b"".join(out)


class PackedChunkIndexes:
    """The chunk indexes an mcap Writer keeps for its summary, as their serialized records in an unnamed
    temporary file (~0.5 KB a chunk) instead of ~5 KB of Python objects each (a dict of every channel's
    message-index offset): read back once, when the Writer writes the summary."""

    def __init__(self) -> None:
        self._spill = tempfile.TemporaryFile()  # noqa: SIM115 - closed once written, gone with the process
        self.count = 0

    def append(self, index: ChunkIndex) -> None:
        builder = RecordBuilder()
        index.write(builder)
        self._spill.write(builder.end())
        self.count += 1

    def __len__(self) -> int:
        return self.count

    def __iter__(self):
        """One record-like object that writes every packed index (the Writer calls `.write(builder)`)."""
        yield self

    def write(self, builder: RecordBuilder) -> None:
        self._spill.seek(0)
        builder.write(self._spill.read())
        self._spill.close()


def pack_chunk_indexes(writer: Writer) -> PackedChunkIndexes:
    """Make `writer` (mcap 1.6) keep its chunk indexes packed; fails loudly if its internals moved."""
    if not isinstance(getattr(writer, "_Writer__chunk_indices", None), list):
        raise RuntimeError("mcap Writer has no chunk index list to pack (mcap version changed?)")
    packed = PackedChunkIndexes()
    writer._Writer__chunk_indices = packed  # noqa: SLF001 - the one list that grows with the file
    return packed


class McapRecorder(Recorder):
    """Writes `<path>` (.mcap): protobuf images, JSON records, a metadata record; flushed every N frames."""

    def __init__(self, path: str | Path, flush_every: int = 30, frame_format: str = "raw",
                 jpeg_quality: int = 90, chunk_size: int = 8 << 20, separate_images: bool = False,
                 background: bool = True) -> None:
        """frame_format: "raw" (RawImage bgr8/mono8, lossless, zstd in the chunk: ~3× cheaper than PNG),
        "png" (lossless CompressedImage) or "jpeg" (lossy, `jpeg_quality`). chunk_size is uncompressed
        bytes: ~10 frames a chunk (a read_field decompresses one); flush() also closes a chunk every
        `flush_every` frames, what a killed run keeps. Chunk indexes wait in a temporary file.
        separate_images=True: images in chunks of their own, so the table is read without decompressing
        them (a 10-minute run's table: 45 s instead of 300 s), but damage in an image chunk then shows
        only when that image is read (off by default: `inspect` and `report` say the file is damaged).
        background=False compresses each chunk on the calling thread (mcap_writer.ChunkWriter)."""
        if frame_format not in FRAME_FORMATS:
            raise ValueError(f"frame_format must be one of {FRAME_FORMATS}, got {frame_format!r}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.flush_every = flush_every
        self.frame_format = frame_format
        self.separate_images = separate_images
        self.jpeg_quality = jpeg_quality
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self.writer = ChunkWriter(self._file, chunk_size=chunk_size, background=background)
        self.chunk_indexes = pack_chunk_indexes(self.writer)
        self.writer.start(profile="", library="stickgait")
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._sticks = {topic: StickAnnotationBytes(c) for topic, c in STICK_COLOURS.items()}
        self.start_ns = time.time_ns()
        self.fps: float | None = None
        self._closed = False

    def begin(self, meta: dict[str, Any]) -> None:
        """Write the run metadata as the MCAP metadata record "stickgait" (every value JSON-encoded)."""
        self.fps = float(meta["fps"]) if meta.get("fps") else None
        self.start_ns = int(meta.get("start_ns", self.start_ns))
        record = {str(k): dumps(v) for k, v in meta.items()}
        record.setdefault("start_ns", dumps(self.start_ns))
        self.writer.add_metadata("stickgait", record)
        self._log(self.start_ns, Log.INFO, f"run started: {meta.get('input', '?')}")

    # -------------------------------------------------------------- channels

    def _channel(self, topic: str, schema: str, proto: type | None = None) -> int:
        if topic not in self._channels:
            if schema not in self._schemas:
                self._schemas[schema] = (register_schema(self.writer, proto) if proto is not None else
                                         self.writer.register_schema(schema, SchemaEncoding.JSONSchema,
                                                                     json_schema(schema)))
            encoding = MessageEncoding.Protobuf if proto is not None else MessageEncoding.JSON
            self._channels[topic] = self.writer.register_channel(topic, encoding, self._schemas[schema])
            if self.separate_images and topic in names.IMAGES:
                self.writer.separate(self._channels[topic])
        return self._channels[topic]

    def _proto(self, topic: str, message: Any, frame: int, ns: int, proto: type | None = None) -> None:
        """A protobuf message, or (with its class `proto`) a Payload of its serialized bytes."""
        proto = proto or type(message)
        cid = self._channel(topic, proto.DESCRIPTOR.full_name, proto)
        data = message if isinstance(message, Payload | bytes) else message.SerializeToString()
        self.writer.add_message(cid, log_time=ns, data=data, publish_time=ns, sequence=frame)

    def _json(self, topic: str, schema: str, payload: dict[str, Any], ns: int) -> None:
        """A JSON record; the payload holds plain values (base.floats / number / exact) or float64 arrays
        (f64: NaN / inf written as null, as base.floats does). orjson writes the same shortest round-trip
        numbers as json, ~20× faster (the DP tables are ~600 floats a frame: json took ~1 ms)."""
        cid = self._channels.get(topic)
        if cid is None:
            cid = self._channel(topic, schema)
        data = orjson.dumps(payload, option=orjson.OPT_SERIALIZE_NUMPY)
        self.writer.add_message(cid, log_time=ns, data=data, publish_time=ns, sequence=payload["frame"])

    def log_time(self, result: FrameResult) -> int:
        """start + frame·1e9/fps (or the frame's own time when fps is unknown)."""
        offset = result.index * 1e9 / self.fps if self.fps else result.time_s * 1e9
        return self.start_ns + round(offset)

    def _log(self, ns: int, level: int, message: str, frame: int = 0) -> None:
        """A foxglove.Log line on /log."""
        self._proto(names.LOG, Log(timestamp=stamp(ns), level=level, message=message, name="stickgait"),
                    frame, ns)

    # -------------------------------------------------------------- frames

    def write(self, result: FrameResult, frame: np.ndarray) -> None:
        self.writer.poll()  # the chunk compressed in the background meanwhile goes to the file
        ns, i, front = self.log_time(result), result.index, result.front
        image = self._frame_image(ns, frame)
        self._proto(names.FRAME, image, i, ns, RawImage if isinstance(image, Payload) else None)
        for topic, mask in ((names.SILHOUETTE, front.silhouette), (names.SKELETON, front.skeleton)):
            self._proto(topic, raw_image_payload(ns, mask, "mono8", mask=True), i, ns, RawImage)
        self._proto(names.SIGMA, raw_image_payload(ns, front.sigma, "32FC1"), i, ns, RawImage)
        potential = front.potential if front.potential is not None else front.potential_squared
        if potential is not None:
            self._proto(names.POTENTIAL, raw_image_payload(ns, potential, "32FC1"), i, ns, RawImage)
        self.writer.start_fills()  # the images are copied into the chunk on a worker while the records go in
        for topic, nodes in ((names.STICK_PREDICTED, result.predicted), (names.STICK_FITTED, result.nodes)):
            self._proto(topic, self._sticks[topic](ns, nodes), i, ns, ImageAnnotations)
        self._records(result, ns)
        level = Log.INFO if result.status == "ok" else Log.WARNING
        self._log(ns, level, f"frame {i}: {result.status}, energy {result.energy:.4g}", i)
        self.frames += 1
        if self.flush_every and self.frames % self.flush_every == 0:
            self.writer.flush()
            release_freed_memory()

    def _frame_image(self, ns: int, frame: np.ndarray) -> ProtoBytesField | CompressedImage:
        """The input frame as RawImage (bgr8 / mono8, a Payload) or as a PNG / JPEG CompressedImage."""
        if self.frame_format == "raw":
            return raw_image_payload(ns, frame, "mono8" if frame.ndim == 2 else "bgr8")
        params = [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality] if self.frame_format == "jpeg" else []
        ok, buf = cv2.imencode("." + self.frame_format, frame, params)
        if not ok:
            raise ValueError("the frame could not be encoded")
        return CompressedImage(timestamp=stamp(ns), frame_id=CAMERA, data=buf.tobytes(),
                               format=self.frame_format)

    def _records(self, r: FrameResult, ns: int) -> None:
        base = {"frame": int(r.index), "time_s": float(r.time_s)}
        self._json(names.FIGURE, "stickgait.Figure", {
            **base, "direction": int(r.direction), "nodes": f64(r.nodes), "predicted": f64(r.predicted),
            "vector": f64(r.vector), "lengths": f64(r.lengths)}, ns)
        predicted: list[float | None] = [None] * len(names.ANGLE_NAMES)
        if r.alpha_predicted is not None:
            ap = np.asarray(r.alpha_predicted, dtype=float)
            predicted = floats(np.concatenate([ap, figure.clinical_angles(ap)]))
        fitted = floats(np.concatenate([r.alpha, r.clinical]))
        for topic, f, p in zip(ANGLE_TOPICS, fitted, predicted, strict=True):
            self._json(topic, "stickgait.Angle", {**base, "fitted": f, "predicted": p}, ns)
        self._json(names.STATUS, "stickgait.Status", {
            **base, "status": r.status, "code": names.status_code(r.status),
            "head_score": None if r.head_score is None else number(r.head_score),
            "flags": jsonable(r.flags)}, ns)
        self._json(names.ENERGY, "stickgait.Energy", {
            **base, "energy": number(r.energy), "stick_energy": f64(r.stick_energy)}, ns)
        for topic, area, table in zip(DP_TOPICS, r.areas or [], r.tables or [], strict=False):
            flat = np.asarray(table, dtype=np.float64).ravel()
            self._json(topic, "stickgait.DPTable", {
                **base, "origin": [float(v) for v in area.origin], "step": float(area.step),
                "shape": [int(n) for n in area.shape], "table_shape": list(np.shape(table)),
                "table": flat if np.isfinite(flat).all() else exact(flat)}, ns)

    def close(self) -> None:
        """Finish the file (summary, statistics, footer); idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self.writer.finish()
        finally:
            self._file.close()
