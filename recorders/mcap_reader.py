"""Reading stickgait MCAP files: the poses table from the JSON records, and images or fields.

With a summary (a finished file) the seeking reader is used; without one (the writer was killed) the
file is read sequentially with NonSeekingReader up to its last complete chunk. Many frames of one field
are read in one pass that decompresses only the chunks whose time range holds one of them.
"""

from __future__ import annotations

import bisect
import io
import json
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from mcap.data_stream import ReadDataStream
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Chunk, ChunkIndex, Message
from mcap.stream_reader import breakup_chunk
from mcap.summary import Summary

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
    """One image / field / DP table of frame `frame`, from the chunks that can hold it (read_mcap_fields:
    one chunk of a finished file, not every chunk up to the frame)."""
    got = read_mcap_fields(path, topic, [frame])
    if frame not in got:
        raise InputError(path, f"no {topic} at frame {frame}")
    return got[frame]


def read_mcap_fields(path: Path, topic: str, frames: Iterable[int]) -> dict[int, np.ndarray]:
    """frame → image / field / DP table of `topic` for each of `frames` the file holds, in one pass.

    The sink sets sequence = frame and log_time = start + frame·1e9/fps, so with a summary only the
    chunks holding the topic and one of the wanted log times are decompressed (the others only when the
    run had no fps or a message read contradicts that mapping); only the wanted messages are decoded."""
    wanted, out = {int(f) for f in frames}, {}
    if not wanted:
        return out
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        reader.get_header()
        try:
            summary = reader.get_summary()
        except Exception:  # noqa: BLE001 - no footer: read sequentially below
            summary = None
        if summary is not None and summary.chunk_indexes:
            meta = next((parse_meta(m.metadata) for m in reader.iter_metadata() if m.name == "stickgait"), {})
            return sorted_by_frame(indexed_fields(f, summary, topic, wanted, meta))
    scan = Scan(path, (topic,))  # no summary (or no chunks): every message of the topic, in file order
    for t, message in scan.messages():
        if message.sequence in wanted and message.sequence not in out:
            out[message.sequence] = decode_message(t, message.data, scan.schemas.get(message.channel_id, ""))
            if len(out) == len(wanted):
                break
    return sorted_by_frame(out)


def sorted_by_frame(fields: dict[int, np.ndarray]) -> dict[int, np.ndarray]:
    return {k: fields[k] for k in sorted(fields)}


def expected_log_time(meta: dict[str, Any], frame: int) -> int | None:
    """The log_time McapRecorder.log_time gives frame `frame` (None when the run had no fps)."""
    fps = float(meta["fps"]) if meta.get("fps") else None
    if fps is None or "start_ns" not in meta:
        return None
    return int(meta["start_ns"]) + round(frame * 1e9 / fps)


def indexed_fields(f: io.BufferedReader, summary: Summary, topic: str, wanted: set[int],
                   meta: dict[str, Any]) -> dict[int, np.ndarray]:
    """The wanted frames of `topic` from the chunks the summary's chunk indexes point to: first those
    whose time range holds a wanted frame's log time not yet found (or, if none does, the first chunk, to
    check the mapping); the rest only if a frame is still missing and not every message of the topic
    read sat at its frame's log time (then the mapping cannot be trusted)."""
    channels = {cid for cid, ch in summary.channels.items() if ch.topic == topic}
    chunks = [c for c in summary.chunk_indexes
              if not c.message_index_offsets or channels & c.message_index_offsets.keys()]
    times = {expected_log_time(meta, k): k for k in wanted}
    if None in times:  # no fps: every chunk of the topic
        first, rest = [(c, wanted) for c in chunks], []
    else:
        order = sorted(times)
        held = [{times[t] for t in order[bisect.bisect_left(order, c.message_start_time):
                                         bisect.bisect_right(order, c.message_end_time)]} for c in chunks]
        first = [(c, h) for c, h in zip(chunks, held, strict=True) if h] or [(c, set()) for c in chunks[:1]]
        rest = [(c, wanted) for c, h in zip(chunks, held, strict=True) if not h]
    out: dict[int, np.ndarray] = {}
    seen = confirmed = 0
    for group in (first, rest):
        if group is rest and seen and confirmed == seen:
            break  # the mapping held for every message read: the skipped chunks hold no wanted frame
        for chunk_index, frames in group:
            if len(out) == len(wanted):
                return out
            if frames and frames <= out.keys():
                continue  # its wanted frames were found in an earlier chunk
            for record in read_chunk(f, chunk_index):
                if not isinstance(record, Message) or record.channel_id not in channels:
                    continue
                seen += 1
                confirmed += record.log_time == expected_log_time(meta, record.sequence)
                if record.sequence in wanted and record.sequence not in out:
                    channel = summary.channels[record.channel_id]
                    schema = summary.schemas.get(channel.schema_id)
                    out[record.sequence] = decode_message(topic, record.data, schema.name if schema else "")
    return out


def read_chunk(f: io.BufferedReader, chunk_index: ChunkIndex) -> list:
    """The records of one chunk, its CRC checked (as SeekingReader.iter_messages reads a chunk)."""
    f.seek(chunk_index.chunk_start_offset + 1 + 8, io.SEEK_SET)  # past the record's opcode and length
    return breakup_chunk(Chunk.read(ReadDataStream(f)), validate_crc=True)


def decode_message(topic: str, data: bytes, schema: str) -> np.ndarray:
    """The array of one message of an image / field topic or of a DP table topic (JSON)."""
    if topic.startswith("/dp/"):
        payload = json.loads(data)
        return np.array(payload["table"], dtype=float).reshape(payload["table_shape"])
    return decode_image(topic, data, schema)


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
