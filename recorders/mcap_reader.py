"""Reading stickgait MCAP files: the poses table from the JSON records, and single images or fields.

With a summary (a finished file) the seeking reader is used; without one (the writer was killed) the
file is read sequentially with NonSeekingReader up to its last complete chunk.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Message

from tracker.errors import InputError

from . import names
from .readers import build_table, parse_meta, recovered

RAW_ENCODINGS = {"mono8": (np.uint8, 1), "bgr8": (np.uint8, 3), "32FC1": (np.dtype("<f4"), 1)}
TABLE_TOPICS = (names.FIGURE, names.STATUS, names.ENERGY) + tuple(f"/angles/{n}" for n in names.ANGLE_NAMES)


class Scan:
    """Messages of some topics from one MCAP file, with its metadata and whether it was complete."""

    def __init__(self, path: Path, topics: tuple[str, ...]) -> None:
        self.path, self.topics = path, topics
        self.meta: dict[str, Any] = {}
        self.schemas: dict[int, str] = {}  # channel id → schema name of the messages yielded
        self.complete = True
        self.problem = ""

    def messages(self) -> Iterator[tuple[str, Message]]:
        """(topic, message) of the wanted topics, in file order; sets complete/problem on the way."""
        with open(self.path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            reader.get_header()
            try:
                summary = reader.get_summary()
            except Exception as e:  # noqa: BLE001 - no footer: the writer did not finish
                summary, self.problem = None, f"no footer ({type(e).__name__})"
            if summary is not None:
                self.meta = next((parse_meta(m.metadata) for m in reader.iter_metadata()
                                  if m.name == "stickgait"), {})
                wanted = list(self.topics)
                for schema, channel, message in reader.iter_messages(topics=wanted, log_time_order=False):
                    self.schemas[channel.id] = schema.name if schema is not None else ""
                    yield channel.topic, message
                return
        self.complete = False
        self.problem = self.problem or "no summary"
        yield from self._sequential()

    def _sequential(self) -> Iterator[tuple[str, Message]]:
        with open(self.path, "rb") as f:
            try:
                for m in NonSeekingReader(f).iter_metadata():
                    if m.name == "stickgait":
                        self.meta = parse_meta(m.metadata)
                        break
            except Exception:  # noqa: BLE001, S110 - metadata is optional; damage shows below
                pass
        with open(self.path, "rb") as f:
            it = NonSeekingReader(f, validate_crcs=True).iter_messages(topics=list(self.topics),
                                                                      log_time_order=False)
            while True:
                try:
                    schema, channel, message = next(it)
                except StopIteration:
                    return
                except Exception as e:  # noqa: BLE001 - the damaged tail: keep what was read
                    self.problem += f"; stopped at {type(e).__name__}"
                    return
                self.schemas[channel.id] = schema.name if schema is not None else ""
                yield channel.topic, message


def read_mcap_table(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The poses table and run metadata of a .mcap (only the JSON record topics are decoded)."""
    scan = Scan(path, TABLE_TOPICS)
    by_topic: dict[str, dict[int, dict]] = {t: {} for t in TABLE_TOPICS}
    for topic, message in scan.messages():
        payload = json.loads(message.data)
        by_topic[topic][int(payload["frame"])] = payload
    common = set(by_topic[TABLE_TOPICS[0]])
    for t in TABLE_TOPICS[1:]:
        common &= set(by_topic[t])
    frames = sorted(common)
    if not frames and not scan.complete:
        raise InputError(path, f"damaged recording: no complete frame ({scan.problem.strip('; ')})")
    fig, st, en = (by_topic[t] for t in TABLE_TOPICS[:3])
    nodes = np.array([nan_list(fig[i]["nodes"]) for i in frames], dtype=float).reshape(-1, 11, 2)
    angles = {n: np.array([nan(by_topic[f"/angles/{n}"][i]["fitted"]) for i in frames])
              for n in names.ANGLE_NAMES}
    table = build_table(np.array(frames), np.array([fig[i]["time_s"] for i in frames]),
                        [st[i]["status"] for i in frames], np.array([nan(en[i]["energy"]) for i in frames]),
                        nodes, angles)
    meta = dict(scan.meta)
    meta["complete"] = scan.complete
    meta["frames_read"] = len(frames)
    if not scan.complete:
        recovered(path, len(frames), scan.problem.strip("; "))
    return table, meta


def nan(v: float | None) -> float:
    return float("nan") if v is None else float(v)


def nan_list(values: list) -> list[float]:
    return [nan(v) for v in values]


def read_mcap_field(path: Path, topic: str, frame: int) -> np.ndarray:
    """One image / field / DP table of frame `frame`, decoded from its topic only."""
    scan = Scan(path, (topic,))
    for t, message in scan.messages():
        if t.startswith("/dp/"):
            payload = json.loads(message.data)
            if payload["frame"] == frame:
                return np.array(payload["table"], dtype=float).reshape(payload["table_shape"])
        elif message.sequence == frame:
            return decode_image(t, message.data, scan.schemas.get(message.channel_id, ""))
    raise InputError(path, f"no {topic} at frame {frame}")


def decode_image(topic: str, data: bytes, schema: str = "foxglove.RawImage") -> np.ndarray:
    """The array of a CompressedImage (BGR / gray uint8) or RawImage (bgr8, mono8 → bool for masks, 32FC1)."""
    if schema == "foxglove.CompressedImage":
        encoded = np.frombuffer(CompressedImage.FromString(data).data, np.uint8)
        image = cv2.imdecode(encoded, cv2.IMREAD_UNCHANGED)
        if image is None:
            raise ValueError("undecodable compressed image")
        return image
    raw = RawImage.FromString(data)
    dtype, channels = RAW_ENCODINGS[raw.encoding]
    row_bytes = raw.width * np.dtype(dtype).itemsize * channels
    rows = np.frombuffer(raw.data, np.uint8).reshape(raw.height, raw.step)[:, :row_bytes]
    image = np.ascontiguousarray(rows).view(dtype).reshape(raw.height, raw.width, channels)
    image = image[:, :, 0] if channels == 1 else image
    if topic in names.MASKS:
        return image > 0
    return image if topic == names.FRAME else image.astype(np.float32)
