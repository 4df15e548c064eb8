"""Recorder sizes and speed: bytes and CPU time per frame of each format, and memory over a long run.

Usage: python tools/bench_recorders.py [--long N [--sinks rrd,mcap,poses.csv] [--track [--size WxH]]
                                        [--tracemalloc] [--pace FPS] [--rrd-segment-minutes M]]
                                        [--footer-cost N] [--repeat K] [--frames N] [--zstd]
Tracks the bundled 90-frame scene once (timed: tracking + recorders gives the fps of a real run on one
core), then writes its results (--frames N: cycled to N frames a file) through each recorder alone (the
MCAP with each frame format) and through all three at once, each K times (the fastest is printed: CPU time
on a shared machine is noisy). CPU ms/frame counts every thread of the process (rerun encodes and writes on
its own threads, the MCAP compresses on one), so on one core it is what the recorders take from tracking;
the main thread's share is what tracking waits for where those threads have a core of their own.
--zstd compares zstd levels on the MCAP's chunks (bytes and compression time per frame).
With --long N, writes N frames (the 90 results cycled, renumbered) through the --sinks (default all three;
"none" measures the bench alone) and prints the resident memory: the lowest and highest of samples every 10
frames in twelve windows, and its growth per frame, a least-squares line through the samples taken just
after the sinks wrote their queues out (the .rrd's flushes, every 300th frame without one: the MCAP flushes
every 30), from frame N/6 on (by then the .rrd's flush interval has reached its cap). Then the indexes that
grow with the files (the .rrd's: its segment files, chunks and footers; the largest footer is what the sink
held in memory at most), and how long the readers take over the long files. --rrd-segment-minutes M: the
.rrd's segment length (default the recorder's, 5 minutes = 9,000 frames; 0: one file).
--track tracks a looped treadmill scene (one stride, which repeats seamlessly) frame by frame instead, so the
tracker's own memory is in the figure too (--size of its frames). --tracemalloc also traces Python's
allocations: the Python heap's growth per frame and the call sites that grew most. --pace FPS spaces the
writes as a tracker running at FPS would (memory used to grow with wall time).
--footer-cost N measures what rerun's footer holds per .rrd chunk until the file is closed (the one index
that grows in memory with the run): the chunks per frame of the long run times this is its intrinsic growth.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import copy  # noqa: E402
import resource  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
from collections.abc import Iterator  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from recorders.base import FanOut  # noqa: E402
from recorders.mcap_sink import McapRecorder  # noqa: E402
from recorders.poses_recorder import PosesRecorder  # noqa: E402
from recorders.readers import read_field, read_recording, recording_files  # noqa: E402
from recorders.rerun_sink import RerunRecorder  # noqa: E402
from recorders.rrd_reader import complete_prefix  # noqa: E402
from tracker.evaluation import track_scene  # noqa: E402
from tracker.scene import SceneParams, render_scene  # noqa: E402
from tracker.tracking import Tracker, TrackerParams  # noqa: E402

MAKERS = {"rrd": RerunRecorder, "mcap": McapRecorder, "poses.csv": PosesRecorder}
SEGMENTED = {"rrd"}  # sinks that take segment_minutes
ALONE = {"rrd": RerunRecorder, "mcap": McapRecorder,
         "mcap png": lambda p: McapRecorder(p, frame_format="png"),
         "mcap jpeg": lambda p: McapRecorder(p, frame_format="jpeg"), "poses.csv": PosesRecorder}


def rss_mb() -> float:
    """Resident memory of this process now (MB; the peak where /proc is missing)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6
    except OSError:
        return peak_mb()


def peak_mb() -> float:
    """Peak resident memory of this process so far (MB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e6  # ru_maxrss is in KiB on Linux


def frames_of(results, frames, n: int):
    """n (result, frame) pairs: the tracked results cycled, renumbered and re-timed."""
    fps = 30.0
    for i in range(n):
        r = copy.copy(results[i % len(results)])
        r.index, r.time_s = i, i / fps
        yield r, frames[i % len(frames)]


def looped_treadmill(width: int, height: int, fps: float = 30.0) -> SceneParams:
    """A treadmill scene of exactly one stride (the cadence rounded so a stride is a whole number of frames):
    cycled, its frames walk on seamlessly."""
    stride = round(SceneParams().stride_s * fps)
    return SceneParams(width=width, height=height, fps=fps, n_frames=stride, cadence=120.0 * fps / stride)


def tracked_live(scene, n: int) -> Iterator[tuple]:
    """n (result, frame) pairs tracked now, frame by frame, from the scene's frames cycled."""
    frames = scene.frames

    def source():
        for i in range(n):
            yield frames[i % len(frames)]

    for r in Tracker(scene.background, scene.params.fps, TrackerParams()).run(source()):
        yield r, frames[r.index % len(frames)]


class Memory:
    """Resident memory (and Python's heap, when traced) over a run: samples every 10 frames in windows of
    `every` frames (lowest and highest printed), and 'settled' samples taken just after the sinks wrote out
    their queues, where they hold only what stays (the figure for growth)."""

    def __init__(self, every: int, trace: bool) -> None:
        self.every, self.trace = every, trace
        self.window: list[float] = []
        self.marks: list[tuple[float, float]] = []
        self.settled: list[tuple[int, float, float]] = []  # (frames written, RSS MB, Python heap MB)
        self.snapshots: list = []

    def heap_mb(self) -> float:
        return tracemalloc.get_traced_memory()[0] / 1e6 if self.trace else float("nan")

    def sample(self, written: int, settled: bool, wall: float) -> None:
        if settled:
            self.settled.append((written, rss_mb(), self.heap_mb()))
        if written % 10 == 0:
            self.window.append(rss_mb())
        if written % self.every == 0 and self.window:
            low, high = min(self.window), max(self.window)
            self.window.clear()
            self.marks.append((low, high))
            if self.trace and len(self.marks) in (2, 12):
                self.snapshots.append(tracemalloc.take_snapshot())
            print(f"  {written:6d} frames: {wall:7.1f} s written, memory {low:4.0f}–{high:4.0f} MB "
                  f"(peak {peak_mb():4.0f})", flush=True)

    def growth(self, start: int) -> str:
        """KB/frame of the settled samples from frame `start` on (least squares), RSS and Python heap."""
        s = np.array([m for m in self.settled if m[0] >= start])
        if len(s) < 3:
            return "too short to tell"
        rss = np.polyfit(s[:, 0], s[:, 1], 1)[0] * 1e3
        out = (f"{rss:.3f} KB/frame RSS over {len(s)} settled samples "
               f"({s[:, 1].min():.0f}–{s[:, 1].max():.0f} MB)")
        if self.trace:
            out += f", {np.polyfit(s[:, 0], s[:, 2], 1)[0] * 1e3:.4f} KB/frame Python heap"
        return out

    def top_growth(self, k: int = 5) -> list[str]:
        """The k call sites whose traced Python memory grew most between the 2nd and the last window."""
        if len(self.snapshots) < 2:
            return []
        diffs = self.snapshots[-1].compare_to(self.snapshots[0], "lineno")[:k]
        return [f"{d.size_diff / 1e3:+.1f} KB ({d.count_diff:+d} blocks) {d.traceback[0]}" for d in diffs]


def write(rec, pairs, meta: dict, pace: float = 0.0, memory: Memory | None = None) -> tuple[float, float]:
    """Write the (result, frame) `pairs` through `rec` (closing it); (wall s, CPU s), pauses excluded.
    With `memory`, samples it as it goes (settled after every flush of a .rrd among the sinks)."""
    wall = cpu = 0.0
    sinks = rec.recorders if isinstance(rec, FanOut) else [rec]
    rrd = next((s for s in sinks if isinstance(s, RerunRecorder)), None)
    flushed = 0
    t0, c0 = time.perf_counter(), time.process_time()
    with rec:
        rec.begin(meta)
        for r, f in pairs:
            rec.write(r, f)
            if pace:
                wall += time.perf_counter() - t0
                cpu += time.process_time() - c0
                time.sleep(max(0.0, 1.0 / pace - (time.perf_counter() - t0)))
                t0, c0 = time.perf_counter(), time.process_time()
            if memory is not None:
                written = r.index + 1
                settled = rrd._flushed > flushed if rrd is not None else written % 300 == 0  # noqa: SLF001
                flushed = rrd._flushed if rrd is not None else 0  # noqa: SLF001
                memory.sample(written, settled, wall + time.perf_counter() - t0)
    return wall + time.perf_counter() - t0, cpu + time.process_time() - c0


def mcap_indexes(path: Path) -> str:
    """Chunks of an MCAP and the size of its summary (chunk and message-index records grow with the file)."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    chunks = len(summary.chunk_indexes)
    data_end = min(ci.chunk_start_offset + ci.chunk_length + ci.message_index_length
                   for ci in summary.chunk_indexes[-1:])
    return f"{chunks} chunks, summary {(path.stat().st_size - data_end) / 1e6:.2f} MB"


def rrd_indexes(path: Path, n: int) -> str:
    """Segment files, messages (chunks) and footers of a .rrd run: each chunk's footer entry is held in memory
    until its file is closed, so the largest footer bounds what the sink held."""
    files = recording_files(path)
    messages, footers = [], []
    for p in files:
        end, count, _ = complete_prefix(p)
        messages.append(count)
        footers.append(p.stat().st_size - end)  # the end-of-stream message and the footer (its manifest)
    big = int(np.argmax(footers))
    return (f"rrd {len(files)} segment file(s), {sum(messages)} messages ({sum(messages) / n:.3f} a frame: "
            f"chunks, each with an entry in its file's footer, held in memory until the file closes); "
            f"footers {sum(footers) / 1e3:.0f} KB on disk ({sum(footers) / n:.0f} B/frame), the largest "
            f"{footers[big] / 1e3:.0f} KB ({footers[big] / max(1, messages[big]):.0f} B a chunk)")


def zstd_levels(results, scene, out: Path, levels: tuple[int, ...] = (1, 2, 3)) -> None:
    """Bytes and main-thread time per frame of compressing the .mcap's chunks of the scene at each zstd level
    with the writer's window (the fastest of 5 alternating passes; a ratio against the writer's own level)."""
    import zstandard

    from recorders import mcap_writer

    chunks: list[bytes] = []
    keep = mcap_writer.ChunkWriter._write_chunk

    def grab(self, chunk) -> None:
        if chunk.num_messages:
            chunks.append(bytes(chunk.view()))
        keep(self, chunk)

    mcap_writer.ChunkWriter._write_chunk = grab
    try:
        rec = McapRecorder(out / "zstd.mcap")
        write(rec, frames_of(results, scene.frames, len(results)), {"input": "bench", "fps": 30.0})
    finally:
        mcap_writer.ChunkWriter._write_chunk = keep
    window = rec.writer._zstd_window  # noqa: SLF001
    best, size = dict.fromkeys(levels, float("inf")), {}
    for _ in range(5):
        for level in levels:
            params = zstandard.ZstdCompressionParameters.from_level(level, window_log=window)
            z = zstandard.ZstdCompressor(compression_params=params)
            t0 = time.thread_time()
            size[level] = sum(len(z.compress(c)) for c in chunks)
            best[level] = min(best[level], time.thread_time() - t0)
    n, own = len(results), mcap_writer.ZSTD_LEVEL
    for level in levels:
        print(f"  zstd level {level} (window 2^{window}): {size[level] / n / 1024:5.1f} KiB/frame, "
              f"{1000 * best[level] / n:.3f} ms/frame, {best[own] / best[level]:.2f}× level {own}'s speed")


def footer_cost(results, scene, out: Path, n: int, every: int = 5) -> None:
    """Resident memory per .rrd chunk, with rerun's footer and without (FileSink write_footer=False): n
    frames through the .rrd sink flushing every `every` frames (~25 chunks a flush), RSS sampled after each
    flush; the difference of the slopes is what each chunk's footer entry holds until close."""
    import rerun as rr

    real = rr.FileSink
    slopes = {}
    for footer in (True, False):
        rr.FileSink = lambda path, footer=footer: real(path, write_footer=footer)  # the recorder's sink
        try:
            rec = RerunRecorder(out / f"footer_{footer}.rrd", flush_every=every, segment_minutes=None)
            marks = []
            with rec:
                rec.begin({"input": "bench", "fps": 30.0})
                for r, f in frames_of(results, scene.frames, n):
                    rec.write(r, f)
                    if (r.index + 1) % (10 * every) == 0:
                        marks.append((rec.chunks, rss_mb()))
        finally:
            rr.FileSink = real
        m = np.array(marks[len(marks) // 4:])
        slopes[footer] = np.polyfit(m[:, 0], m[:, 1], 1)[0] * 1e3
        print(f"  .rrd {'with' if footer else 'without'} footer: {rec.chunks} chunks, "
              f"{slopes[footer]:.3f} KB/chunk resident")
    print(f"  footer entry: {slopes[True] - slopes[False]:.2f} KB/chunk held until close")


def long_run(args, results, scene, out: Path) -> None:
    """The --long run: memory over N frames through the --sinks, its growth, the indexes, the readers."""
    n, step = args.long, max(1, args.long // 12)
    kinds = [] if args.sinks == "none" else args.sinks.split(",")
    unknown = set(kinds) - set(MAKERS)
    if unknown:
        raise SystemExit(f"--sinks: unknown {sorted(unknown)} (choose from {', '.join(MAKERS)}, or none)")
    if args.track:
        w, h = (int(v) for v in args.size.lower().split("x"))
        scene = render_scene(looped_treadmill(w, h))
        pairs = tracked_live(scene, n)
        what = f"tracked live from a looped {w}×{h} treadmill stride ({len(scene.frames)} frames)"
    else:
        pairs = frames_of(results, scene.frames, n)
        what = f"the {len(results)} results cycled"
    paced = f", paced at {args.pace:g} fps" if args.pace else ""
    traced = ", Python heap traced" if args.tracemalloc else ""
    print(f"long run: {n} frames, {what}, through {', '.join(kinds) or 'no sink'}{paced}{traced}")
    if args.tracemalloc:
        tracemalloc.start()
    start = rss_mb()
    minutes = args.rrd_segment_minutes
    options = {} if minutes is None else {"segment_minutes": minutes or None}
    sink = FanOut(*(MAKERS[k](out / f"long.{k}", **(options if k in SEGMENTED else {})) for k in kinds))
    memory = Memory(step, args.tracemalloc)
    wall, cpu = write(sink, pairs, {"input": "bench", "fps": 30.0}, args.pace, memory)
    print(f"  memory growth from frame {n // 6} to {n}: {memory.growth(n // 6)}; before the run {start:.0f} "
          f"MB, peak {peak_mb():.0f} MB with the close; {1000 * cpu / n:.2f} ms/frame CPU, {wall:.0f} s")
    for line in memory.top_growth():
        print(f"    Python heap grew {line}")
    if args.tracemalloc:
        tracemalloc.stop()
    if not kinds:
        return
    sizes = {k: sum(p.stat().st_size for p in recording_files(out / f"long.{k}")) for k in kinds}
    print("  files: " + ", ".join(f"{k} {v / 1e6:.0f} MB ({v / n / 1024:.1f} KiB/frame)"
                                  for k, v in sizes.items()))
    indexes = []
    if "rrd" in kinds:
        indexes.append(rrd_indexes(out / "long.rrd", n))
    if "mcap" in kinds:
        indexes.append(f"mcap {mcap_indexes(out / 'long.mcap')}")
    print("  indexes: " + "; ".join(indexes))
    for k in ("rrd", "mcap"):
        if k in kinds:
            t0 = time.perf_counter()
            table, _ = read_recording(out / f"long.{k}")
            field = read_field(out / f"long.{k}", "sigma", table["frame"][len(table["frame"]) // 2])
            print(f"  read back {k}: {len(table['frame'])} frames' table and one σ field "
                  f"({field.dtype}) in {time.perf_counter() - t0:.1f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--long", type=int, default=0, help="frames of the long run (18000 = 10 min at 30 fps)")
    ap.add_argument("--sinks", default="rrd,mcap,poses.csv",
                    help="recorders of the long run (comma-separated; none: the bench alone)")
    ap.add_argument("--track", action="store_true", help="the long run tracks a looped scene frame by frame")
    ap.add_argument("--size", default="256x240", help="frame size of the --track scene (WxH)")
    ap.add_argument("--tracemalloc", action="store_true", help="trace the long run's Python allocations")
    ap.add_argument("--pace", type=float, default=0.0, help="space the long run's writes to this frame rate")
    ap.add_argument("--rrd-segment-minutes", type=float, metavar="M",
                    help="the long run's .rrd segment length (default the recorder's; 0: one file)")
    ap.add_argument("--footer-cost", type=int, default=0, metavar="N",
                    help="memory per .rrd chunk with and without rerun's footer (N frames, flushed every 5)")
    ap.add_argument("--repeat", type=int, default=3,
                    help="write each recorder this many times, print the fastest (shared machines are noisy)")
    ap.add_argument("--frames", type=int, default=0, metavar="N",
                    help="frames of each timed write (the results cycled; default the scene once, 90): more "
                         "spreads opening and closing the files as a long run does")
    ap.add_argument("--zstd", action="store_true",
                    help="size and compression time of the MCAP's chunks at zstd levels 1-3")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    scene = render_scene(SceneParams())
    c0 = time.process_time()
    results = track_scene(scene)
    track_ms = 1000 * (time.process_time() - c0) / len(results)
    n, meta = args.frames or len(results), {"input": "bench", "fps": 30.0}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        def fastest(make_sink) -> tuple[float, float, float]:
            """(wall s, CPU s, main thread's CPU s) of the fastest of `repeat` writes of the run (each a new
            recorder): the main thread's is what a tracker waits for where the sinks' threads get a core."""
            def timed() -> tuple[float, float, float]:
                t0 = time.thread_time()
                wall, cpu = write(make_sink(), frames_of(results, scene.frames, n), meta)
                return wall, cpu, time.thread_time() - t0
            return min((timed() for _ in range(args.repeat)), key=lambda wc: wc[1])

        if args.repeat > 0:
            for fmt, make in ALONE.items():
                path = out / f"one.{fmt.replace(' ', '_')}"
                wall, cpu, main = fastest(lambda make=make, path=path: make(path))
                print(f"{fmt:>10}: {path.stat().st_size / n / 1024:7.1f} KiB/frame, "
                      f"{1000 * cpu / n:5.2f} ms/frame CPU ({1000 * main / n:4.2f} main thread), "
                      f"{n / wall:6.0f} frames/s written")
            wall, cpu, main = fastest(lambda: FanOut(*(make(out / f"all.{fmt}")
                                                       for fmt, make in MAKERS.items())))
            print(f" all three: {1000 * cpu / n:5.2f} ms/frame CPU ({1000 * main / n:4.2f} main thread), "
                  f"{n / wall:6.0f} frames/s written ({n} frames a file)")
            both = track_ms + 1000 * cpu / n
            print(f"tracking {track_ms:.1f} ms/frame CPU (this scene, once) + all three recorders: "
                  f"{both:.1f} ms/frame, {1000 / both:.0f} fps on one core")
        if args.zstd:
            zstd_levels(results, scene, out)
        if args.footer_cost:
            print(f"footer cost: {args.footer_cost} frames through the .rrd sink, flushed every 5")
            footer_cost(results, scene, out, args.footer_cost)
        if args.long:
            long_run(args, results, scene, out)


if __name__ == "__main__":
    main()
