"""An mcap Writer whose chunks are built in place: one reused buffer that images are copied (or converted)
straight into (on a worker thread), one reused zstd context, and ISA-L's CRC-32; a full chunk is compressed
on another worker thread while the next one fills (the main thread, which the tracker waits for, only packs
the records in).

mcap 1.6's Writer builds every message record in a BytesIO (a frame's ~0.8 MB of images copied three
times, into fresh pages: about half the sink's CPU went to page faults), makes a new zstd context per chunk
and takes zlib's CRC-32 (~1 GB/s, ISA-L's is ~10× faster). The bytes written are the same records: the
chunk, message-index, chunk-index and summary records are still written by mcap's own record classes.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import Chunk, ChunkIndex
from mcap.writer import CompressionType, Writer

try:  # the same CRC-32 (zlib's polynomial), ~10× faster
    from isal.isal_zlib import crc32
except ImportError:  # pragma: no cover - isal has no wheel for this platform
    from zlib import crc32

MESSAGE_HEADER = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log and publish time
MESSAGE_FIELDS = 2 + 4 + 8 + 8  # the record length counts the fields after it, then the data
# With the chunk-sized window (ChunkWriter): level 2 compresses the bench's chunks 1.35× faster than level 3
# (zstandard's default; ~0.23 ms a frame) for 7 % more bytes; level 1 is 1.13× faster again but 18 % larger
# (tools/bench_recorders.py --zstd); tuning level 3 (min_match 6) gained only 4 %.
ZSTD_LEVEL = 2


def widen_span(span: Any, first: bool, log_time: int) -> None:
    """Widen the message_start_time … message_end_time of a chunk or the file's statistics to log_time
    (first: the span's first message sets both)."""
    if first:
        span.message_start_time = span.message_end_time = log_time
    elif log_time < span.message_start_time:
        span.message_start_time = log_time
    elif log_time > span.message_end_time:
        span.message_end_time = log_time

class Payload:
    """Message data written straight into the chunk: `nbytes` of it, by `write_into(uint8 array)`."""

    nbytes: int

    def write_into(self, out: np.ndarray) -> None:
        raise NotImplementedError


def varint(n: int) -> bytes:
    """Protobuf's base-128 varint of a non-negative int."""
    out = bytearray()
    while n >= 0x80:
        out.append((n & 0x7F) | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


class ProtoBytesField(Payload):
    """A protobuf message whose `bytes` field `field_number` is filled in place, serialized as protobuf
    does (fields in number order): `head` (the fields numbered below it), the field's tag and `size`, the
    bytes `fill(out)` writes into the uint8 array `out`, then `tail` (the fields numbered above it)."""

    def __init__(self, head: bytes, field_number: int, size: int, fill: Callable[[np.ndarray], None],
                 tail: bytes = b"") -> None:
        self.head = head + varint(field_number << 3 | 2) + varint(size)
        self.size, self.fill, self.tail = size, fill, tail
        self.nbytes = len(self.head) + size + len(tail)

    def write_into(self, out: np.ndarray) -> None:
        h, n = len(self.head), self.size
        out[:h] = np.frombuffer(self.head, np.uint8)
        self.fill(out[h:h + n])
        out[h + n:] = np.frombuffer(self.tail, np.uint8)


class ChunkBuffer:
    """The records of the chunk being built, in one buffer reused for every chunk (mcap's ChunkBuilder
    interface, as the Writer uses it); message indexes as (log time, offset) lists per channel. Bytes are
    copied in through a memoryview of the buffer and headers packed in place (~2 µs less a message than
    numpy slices); the buffer is numpy's, left untouched until written (a lane never used costs nothing).
    With a `filler` (one worker thread), Payloads are written into their reserved bytes there instead, in a
    batch per `start_fills()` (the images' copies let go of the GIL); anything that reads or moves the
    buffer (view, growth) waits for them first."""

    def __init__(self, capacity: int, filler: ThreadPoolExecutor | None = None) -> None:
        self.count = 0
        self.filler = filler
        self._todo: list[tuple[Payload, np.ndarray]] = []  # Payloads reserved, not yet given to the filler
        self._fill: Future | None = None  # the last batch given to it
        self._allocate(max(capacity, 1 << 16))
        self.num_messages = 0
        self.message_start_time = self.message_end_time = 0
        self.message_indices: dict[int, list[tuple[int, int]]] = {}

    def _allocate(self, size: int) -> None:
        """A new buffer of `size` bytes holding the records so far."""
        grown = np.empty(size, dtype=np.uint8)
        if hasattr(self, "_buf"):
            self.wait_fills()
            grown[:self.count] = self._buf[:self.count]
        self._buf, self._bytes = grown, memoryview(grown)

    def _reserve(self, n: int) -> int:
        """Room for the next `n` bytes (the buffer grown when full), counted as written; their offset."""
        start = self.count
        if start + n > len(self._buf):
            self._allocate(max(start + n, 2 * len(self._buf)))
        self.count = start + n
        return start

    def add_record(self, record: Any) -> None:
        """A schema or channel record (written by its mcap record class)."""
        builder = RecordBuilder()
        record.write(builder)
        data = builder.end()
        start = self._reserve(len(data))
        self._bytes[start:self.count] = data

    add_channel = add_schema = add_record

    def add_message(self, channel_id: int, sequence: int, log_time: int, publish_time: int,
                    data: bytes | Payload) -> None:
        widen_span(self, self.num_messages == 0, log_time)
        index = self.message_indices.get(channel_id)
        if index is None:
            index = self.message_indices[channel_id] = []
        index.append((log_time, self.count))
        self.num_messages += 1
        payload = isinstance(data, Payload)
        n = data.nbytes if payload else len(data)
        start = self._reserve(MESSAGE_HEADER.size + n)
        MESSAGE_HEADER.pack_into(self._bytes, start, Opcode.MESSAGE, MESSAGE_FIELDS + n, channel_id, sequence,
                                 log_time, publish_time)
        if payload and self.filler is not None:
            self._todo.append((data, self._buf[start + MESSAGE_HEADER.size:self.count]))
        elif payload:
            data.write_into(self._buf[start + MESSAGE_HEADER.size:self.count])
        else:
            self._bytes[start + MESSAGE_HEADER.size:self.count] = data

    def start_fills(self) -> None:
        """Give the Payloads reserved so far to the filler (one job; its worker runs jobs in order)."""
        if self._todo:
            todo, self._todo = self._todo, []
            self._fill = self.filler.submit(fill_all, todo)

    def wait_fills(self) -> None:
        """Every Payload reserved so far written into the buffer (the last job waited for: the earlier are
        done before it)."""
        self.start_fills()
        if self._fill is not None:
            fill, self._fill = self._fill, None
            fill.result()

    def view(self) -> memoryview:
        """The chunk's records so far (valid until the next add), Payloads written."""
        self.wait_fills()
        return memoryview(self._buf[:self.count])

    def end(self) -> memoryview:
        return self.view()

    def reset(self) -> None:
        self.wait_fills()  # (done already: the chunk was read before it is reset)
        self.count = self.num_messages = 0
        self.message_start_time = self.message_end_time = 0
        self.message_indices = {}


def fill_all(todo: list[tuple[Payload, np.ndarray]]) -> None:
    """On the filler thread: write each Payload into its bytes."""
    for payload, out in todo:
        payload.write_into(out)


def message_index_record(channel_id: int, records: list[tuple[int, int]]) -> bytes:
    """A MessageIndex record (as mcap.records.MessageIndex writes it), packed in one go."""
    entries = np.array(records, dtype="<u8").tobytes()
    head = struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 2 + 4 + len(entries), channel_id, len(entries))
    return head + entries


class ChunkLanes:
    """The Writer's chunk builder as two: messages of the `separated` channels (the images) in chunks of
    their own, all others in theirs, so a reader of the small records (the poses table) decompresses only
    those (a 10-minute .mcap's table took 5 minutes when every 8 MB image chunk held some). Schemas and
    channels go into both (identical repeats are allowed): each chunk read alone knows its channels."""

    def __init__(self, chunk_size: int, filler: ThreadPoolExecutor | None = None) -> None:
        # Both as large as a chunk grows (numpy leaves the pages untouched until written): growing the
        # records' lane from 1 MB by doubling copied 15 MB into fresh pages per file.
        self.capacity = chunk_size + chunk_size // 4
        self.filler = filler
        self.records = ChunkBuffer(self.capacity, filler)
        self.separate = ChunkBuffer(self.capacity, filler)
        self.separated: set[int] = set()
        self._spares: dict[str, ChunkBuffer] = {}

    def swap(self, chunk: ChunkBuffer) -> None:
        """Give `chunk`'s lane its spare buffer (made when first needed), and keep `chunk` as the next spare:
        `chunk` is being compressed, and is written and reset before this lane swaps again."""
        lane = "records" if chunk is self.records else "separate"
        spare = self._spares.get(lane) or ChunkBuffer(self.capacity, self.filler)
        self._spares[lane] = chunk
        setattr(self, lane, spare)

    def add_record(self, record: Any) -> None:
        self.records.add_record(record)
        self.separate.add_record(record)

    add_channel = add_schema = add_record

    def start_fills(self) -> None:
        self.records.start_fills()
        self.separate.start_fills()

    @property
    def count(self) -> int:
        return max(self.records.count, self.separate.count)


class ChunkWriter(Writer):
    """mcap.writer.Writer (zstd chunks) with chunks built in place (ChunkBuffer), `Payload` message data
    written straight into them, one zstd context for every chunk and a fast CRC-32; the messages of channels
    given to `separate()` go to chunks of their own (ChunkLanes).

    background=True compresses a finished chunk on a worker thread (zstd lets go of the GIL: ~0.8 ms a
    frame off the main thread, tools/bench_recorders.py) while its lane fills a second buffer; at most one
    chunk is in flight, written in order when done (`poll()`, called once a frame), before the next one goes,
    or at finish(). A killed run can so lose the chunk in flight too (written a frame after it closed).
    It also writes the Payloads (the images) into the chunk on a second worker, a frame's in one batch once
    `start_fills()` is called (the caller meanwhile goes on; ChunkBuffer waits before the bytes are read)."""

    def __init__(self, output: Any, chunk_size: int = 8 << 20, level: int = ZSTD_LEVEL,
                 background: bool = True) -> None:
        super().__init__(output, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        for name in ("chunk_builder", "statistics", "record_builder", "stream", "chunk_indices"):
            if not hasattr(self, f"_Writer__{name}"):
                raise RuntimeError(f"mcap Writer has no {name} (mcap version changed?)")
        self._filler = ThreadPoolExecutor(1, thread_name_prefix="mcap-fill") if background else None
        self._lanes = ChunkLanes(chunk_size, self._filler)
        self._Writer__chunk_builder = self._lanes
        self._stats = self._Writer__statistics
        self._chunk_size = chunk_size
        # A window as large as the chunk: every earlier frame in it can be matched (the background repeats);
        # level 3's own window (2 MiB, ~2 frames at 256×240) left chunks ~25 % larger and slower.
        window = self._zstd_window = min(max((chunk_size - 1).bit_length(), 10), 27)
        params = zstandard.ZstdCompressionParameters.from_level(level, window_log=window)
        self._zstd = zstandard.ZstdCompressor(compression_params=params)
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="mcap-zstd") if background else None
        self._inflight: tuple[ChunkBuffer, Future] | None = None
        self._finishing = False

    def separate(self, channel_id: int) -> None:
        """Put the messages of `channel_id` in chunks of their own (with the other separated channels')."""
        self._lanes.separated.add(channel_id)

    def add_message(self, channel_id: int, log_time: int, data: bytes | Payload, publish_time: int,
                    sequence: int = 0) -> None:
        """As Writer.add_message; `data` may be a Payload (written straight into the chunk)."""
        stats = self._stats
        widen_span(stats, stats.message_count == 0, log_time)
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        lanes = self._lanes  # the lane of the channel (ChunkLanes), inline: this runs ~50 times a frame
        chunk = lanes.separate if channel_id in lanes.separated else lanes.records
        chunk.add_message(channel_id, sequence, log_time, publish_time, data)
        if chunk.count > self._chunk_size:
            self._write_chunk(chunk)

    def _Writer__finalize_chunk(self) -> None:  # noqa: N802 - overrides Writer's private method
        """Write the chunks being built (the records' first: a killed run keeps its table); at finish(), wait
        for them to be written."""
        self._write_chunk(self._lanes.records)
        self._write_chunk(self._lanes.separate)
        if self._finishing:
            self.drain()

    def finish(self) -> None:
        """Write the last chunks, then the summary (Writer.finish); stop the worker."""
        self._finishing = True
        try:
            super().finish()
        finally:
            for pool in (self._pool, self._filler):
                if pool is not None:
                    pool.shutdown()

    def start_fills(self) -> None:
        """Give the Payloads added so far to the filler thread (a frame's images in one job)."""
        self._lanes.start_fills()

    def poll(self) -> None:
        """Write the chunk in flight if it is compressed by now."""
        if self._inflight is not None and self._inflight[1].done():
            self.drain()

    def _compress(self, data: memoryview) -> tuple[bytes, int]:
        return self._zstd.compress(data), crc32(data)

    def _write_chunk(self, chunk: ChunkBuffer) -> None:
        """Compress and write `chunk` (in the background: its lane gets the spare buffer meanwhile)."""
        if chunk.num_messages == 0:
            return
        self.drain()  # one chunk in flight at a time: chunks are written in order
        self._Writer__statistics.chunk_count += 1
        if self._pool is None:
            self._write_compressed(chunk, *self._compress(chunk.view()))
            return
        self._inflight = (chunk, self._pool.submit(self._compress, chunk.view()))
        self._lanes.swap(chunk)

    def drain(self) -> None:
        """Wait for the chunk in flight, if any, and write it (and flush the stream, for a killed run)."""
        if self._inflight is None:
            return
        chunk, future = self._inflight
        compressed, crc = future.result()  # interrupted here, the chunk is still in flight for finish()
        self._inflight = None
        self._write_compressed(chunk, compressed, crc)
        self._Writer__stream.flush()

    def _write_compressed(self, chunk: ChunkBuffer, compressed: bytes, crc: int) -> None:
        """Write `chunk` as its compressed bytes, then its message indexes; remember its chunk index; reset
        it."""
        data = chunk.view()
        record = Chunk(compression="zstd", data=compressed, message_start_time=chunk.message_start_time,
                       message_end_time=chunk.message_end_time, uncompressed_crc=crc,
                       uncompressed_size=len(data))
        builder, stream = self._Writer__record_builder, self._Writer__stream
        self._Writer__flush()
        chunk_start = stream.tell()
        record.write(builder)
        chunk_length = builder.count
        self._Writer__flush()
        index_start = stream.tell()
        offsets, indexes = {}, []
        for channel_id, records in chunk.message_indices.items():
            offsets[channel_id] = index_start + sum(map(len, indexes))
            indexes.append(message_index_record(channel_id, records))
        builder.write(b"".join(indexes))
        self._Writer__flush()
        self._Writer__chunk_indices.append(ChunkIndex(
            message_start_time=record.message_start_time, message_end_time=record.message_end_time,
            chunk_start_offset=chunk_start, chunk_length=chunk_length, message_index_offsets=offsets,
            message_index_length=sum(map(len, indexes)), compression=record.compression,
            compressed_size=len(compressed), uncompressed_size=record.uncompressed_size))
        chunk.reset()
