"""The sinks' fast encoders give what the slow, obvious ones give: float16 as numpy rounds it, protobuf
bytes as protobuf serializes them, and MCAP files whose records read back as mcap's own Writer's do."""

from __future__ import annotations

import io
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mcap")

from mcap.reader import make_reader  # noqa: E402
from mcap.well_known import MessageEncoding, SchemaEncoding  # noqa: E402
from mcap.writer import CompressionType, Writer  # noqa: E402

from recorders.mcap_sink import (  # noqa: E402
    STICK_COLOURS,
    StickAnnotationBytes,
    raw_image,
    raw_image_payload,
    stick_annotations,
)
from recorders.mcap_writer import ChunkWriter, Payload  # noqa: E402
from recorders.rerun_columns import to_float16  # noqa: E402

RERUN = Path(shutil.which("rerun") or Path(sys.executable).with_name("rerun"))


def filled(payload: Payload) -> bytes:
    out = np.full(payload.nbytes, 0xEE, dtype=np.uint8)  # not zeros: every byte must be written
    payload.write_into(out)
    return out.tobytes()


def test_float16_conversion_rounds_every_float32_as_numpy_does():
    """OpenCV's F16C conversion against numpy's astype on random bit patterns (every exponent: subnormal,
    overflowing to inf, NaN) and the edge cases (ties, the largest float16, signed zero)."""
    rng = np.random.default_rng(4)
    x = rng.integers(0, 2**32, size=240 * 256 * 8, dtype=np.uint64).astype(np.uint32).view(np.float32)
    x[:16] = [0.0, -0.0, np.inf, -np.inf, np.nan, 65504, 65519.99, 65520, 2.0**-25, 2.0**-24 * 1.5,
              1 + 2.0**-11, 1 + 3 * 2.0**-11, 6.1e-5, -1e30, 1e-40, 0.1]
    fields = x.reshape(8, 240, 256)
    got = np.empty(fields.shape, np.float16)
    for field, out in zip(fields, got, strict=True):
        to_float16(field, out)
    with np.errstate(over="ignore"):
        want = fields.astype(np.float16)
    nan = np.isnan(want)
    np.testing.assert_array_equal(np.isnan(got), nan)
    np.testing.assert_array_equal(got.view(np.uint16)[~nan], want.view(np.uint16)[~nan])  # bit for bit
    f64 = rng.random((4, 5)) * 1e5  # not float32: numpy's direct rounding (no double rounding)
    out = np.empty((4, 5), np.float16)
    with np.errstate(over="ignore"):
        to_float16(f64, out)
        np.testing.assert_array_equal(out, f64.astype(np.float16))


@pytest.mark.parametrize("encoding", ("bgr8", "mono8", "32FC1", "mask"))
def test_raw_image_payload_is_the_bytes_protobuf_serializes(encoding):
    rng = np.random.default_rng(1)
    image = {"bgr8": rng.integers(0, 256, (24, 31, 3), dtype=np.uint8),
             "mono8": rng.integers(0, 256, (24, 31), dtype=np.uint8),
             "32FC1": rng.normal(size=(24, 31)).astype(np.float32),
             "mask": rng.random((24, 31)) > 0.7}[encoding]
    ns = 1_765_000_000_123_456_789
    if encoding == "mask":
        got = filled(raw_image_payload(ns, image, "mono8", mask=True))
        assert got == raw_image(ns, image.astype(np.uint8) * 255, "mono8").SerializeToString()
    else:
        want = raw_image(ns, image, encoding).SerializeToString()
        assert filled(raw_image_payload(ns, image, encoding)) == want
    strided = np.asarray(image)[:, ::2]  # not contiguous: copied in the same row order
    enc = "mono8" if encoding == "mask" else encoding
    want = raw_image(ns, strided.astype(np.uint8) * 255 if encoding == "mask" else strided, enc)
    assert filled(raw_image_payload(ns, strided, enc, mask=encoding == "mask")) == want.SerializeToString()


def test_stick_annotation_bytes_are_the_bytes_protobuf_serializes():
    rng = np.random.default_rng(2)
    for topic, colour in STICK_COLOURS.items():
        encode = StickAnnotationBytes(colour)
        for k in range(20):
            nodes = rng.uniform(-5, 300, (11, 2))
            ns = 1_765_000_000_000_000_000 + k * 33_333_333
            assert encode(ns, nodes) == stick_annotations(ns, nodes, colour).SerializeToString(), topic
        nodes[3, 1] = np.nan  # a figure with a NaN node draws nothing, as no figure does
        assert encode(5, nodes) == b"" == stick_annotations(5, nodes, colour).SerializeToString()
        assert encode(5, None) == b""


def write_messages(writer: Writer, messages: list[tuple[int, int, object]]) -> None:
    writer.start(profile="", library="test")
    schema = writer.register_schema("test.Blob", SchemaEncoding.JSONSchema, b"{}")
    channels = [writer.register_channel(f"/topic/{k}", MessageEncoding.JSON, schema) for k in range(3)]
    for seq, (channel, t, data) in enumerate(messages):
        writer.add_message(channels[channel], log_time=t, data=data, publish_time=t, sequence=seq)
        if seq == 40:
            writer.flush()  # a chunk closed early, as McapRecorder.flush_every does
    writer.finish()


class Pixels(Payload):
    def __init__(self, data: bytes) -> None:
        self.data, self.nbytes = data, len(data)

    def write_into(self, out: np.ndarray) -> None:
        out[:] = np.frombuffer(self.data, np.uint8)


def test_chunk_writer_writes_what_mcaps_writer_writes(tmp_path):
    """The same messages (bytes and Payloads, some larger than a chunk) through mcap's Writer and through
    ChunkWriter: the same messages, chunk boundaries, time ranges, statistics and message indexes, every
    CRC valid, and `rerun mcap check` passes."""
    rng = np.random.default_rng(3)
    sizes = rng.integers(1, 40_000, 120)
    sizes[[7, 70]] = 300_000  # larger than a chunk: a chunk of its own
    blobs = [rng.integers(0, 4, n, dtype=np.uint8).tobytes() for n in sizes]  # compressible
    times = np.cumsum(rng.integers(0, 3_000_000, len(blobs))) + 10**18
    times[5], times[50] = times[3], times[60] + 1  # out of order: time ranges are min / max
    plain = [(k % 3, int(t), b) for k, (t, b) in enumerate(zip(times, blobs, strict=True))]
    mixed = [(c, t, Pixels(b) if k % 2 else b) for k, (c, t, b) in enumerate(plain)]
    files = {}
    for name, make, messages in (("mcap", lambda f: Writer(f, chunk_size=200_000,
                                                            compression=CompressionType.ZSTD), plain),
                                 ("chunk", lambda f: ChunkWriter(f, chunk_size=200_000), mixed)):
        buf = io.BytesIO()
        write_messages(make(buf), messages)
        files[name] = buf.getvalue()
        (tmp_path / f"{name}.mcap").write_bytes(files[name])
    read = {}
    for name, data in files.items():
        reader = make_reader(io.BytesIO(data), validate_crcs=True)
        summary = reader.get_summary()
        got = [(ch.topic, m.log_time, m.sequence, m.data)
               for _, ch, m in reader.iter_messages(log_time_order=False)]
        chunks = [(c.message_start_time, c.message_end_time, c.uncompressed_size,
                   sorted(c.message_index_offsets)) for c in summary.chunk_indexes]
        stats = summary.statistics
        read[name] = got, chunks, (stats.message_count, stats.chunk_count, dict(stats.channel_message_counts),
                                   stats.message_start_time, stats.message_end_time)
    assert read["chunk"] == read["mcap"]
    assert len(read["mcap"][1]) >= 4
    want = [(f"/topic/{c}", t, k, b) for k, (c, t, b) in enumerate(plain)]
    assert read["chunk"][0] == want
    # message indexes: the offsets of each channel's messages in its chunk, read through the index
    reader = make_reader(io.BytesIO(files["chunk"]), validate_crcs=True)
    by_topic = [(ch.topic, m.log_time) for _, ch, m in reader.iter_messages(topics=["/topic/1"])]
    assert by_topic == sorted((f"/topic/{c}", t) for c, t, _ in plain if c == 1)
    if RERUN.exists():
        done = subprocess.run([str(RERUN), "mcap", "check", str(tmp_path / "chunk.mcap")],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stdout + done.stderr


def test_rows_sent_from_a_row_buffer_are_never_overwritten(tmp_path):
    """send_columns takes a RowBuffer's bytes without copying (it holds them until the chunk is written): the
    next rows go to a new buffer, and the file holds every row as it was sent."""
    import rerun as rr

    from recorders.rerun_columns import PendingColumns, segmentation_buffer_columns
    from recorders.rrd_reader import entity_columns, open_store

    path = tmp_path / "rows.rrd"
    rec = rr.RecordingStream("test", recording_id="rows")
    rec.set_sinks(rr.FileSink(path))
    rec.log("/m", rr.SegmentationImage.from_fields(format=rr.components.ImageFormat(
        width=4, height=3, channel_datatype="U8")), static=True)
    pending = PendingColumns()
    for k in range(9):
        pending.add_row("/m", segmentation_buffer_columns, k, k / 30, 12, 36)[:] = k  # 3 rows a buffer
        if k % 3 == 2:
            pending.send(rec)  # no flush: rerun may still be encoding the rows when the next are written
    rec.flush()
    rec.disconnect()
    cols = entity_columns(open_store(path), "/m", "SegmentationImage:buffer")["/m"]
    assert [set(v[0]) for v in cols["values"].to_pylist()] == [{k} for k in range(9)]


def test_float_arrays_go_to_json_as_base_floats_writes_them():
    """f64 arrays through orjson: the same JSON as base.floats' lists (shortest numbers of the float64
    values, float32 inputs widened first, NaN and ±inf as null)."""
    import orjson

    from recorders.base import floats
    from recorders.mcap_sink import f64

    rng = np.random.default_rng(5)
    for a in (rng.normal(size=(11, 2)) * 300, rng.normal(size=7).astype(np.float32),
              np.array([0.1, np.nan, np.inf, -np.inf, -0.0, 1e16, 5e-324, 1 / 3])):
        assert orjson.dumps(f64(a), option=orjson.OPT_SERIALIZE_NUMPY) == orjson.dumps(floats(a))
    assert f64(None) is None
