"""Recorder sizes and speed: bytes and CPU time per frame of each format, and memory over a long run.

Usage: python tools/bench_recorders.py [--long N] [--pace FPS] [--repeat K]
Tracks the bundled 90-frame scene once (timed: tracking + recorders gives the fps of a real run on one
core), then writes its results through each recorder alone (the MCAP with each frame format) and through
all three at once, each K times (the fastest is printed: CPU time on a shared machine is noisy). CPU
ms/frame counts every thread of the process (rerun encodes and writes on its own threads), so on one core
it is what the recorders take from tracking.
With --long N, writes N frames (the 90 results cycled, renumbered) through all three and prints the
resident memory (lowest and highest of samples every 10 frames) in twelve windows, its growth per frame
(least-squares lines through the windows), the indexes that grow with the file, and how long the readers
take over the long files.
--pace FPS spaces the writes as a tracker running at FPS would (memory used to grow with wall time).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import copy  # noqa: E402
import resource  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from recorders.base import FanOut  # noqa: E402
from recorders.mcap_sink import McapRecorder  # noqa: E402
from recorders.poses_recorder import PosesRecorder  # noqa: E402
from recorders.readers import read_field, read_recording  # noqa: E402
from recorders.rerun_sink import RerunRecorder  # noqa: E402
from recorders.rrd_reader import complete_prefix  # noqa: E402
from tracker.evaluation import track_scene  # noqa: E402
from tracker.scene import SceneParams, render_scene  # noqa: E402

MAKERS = {"rrd": RerunRecorder, "mcap": McapRecorder, "poses.csv": PosesRecorder}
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


def write(rec, results, frames, n: int, meta: dict, pace: float = 0.0, every: int = 0,
          marks: list[tuple[float, float]] | None = None) -> tuple[float, float]:
    """Write n frames through `rec` (closing it); (wall s, CPU s), pauses excluded. The memory is sampled
    every 10 frames; every `every` frames the window's lowest and highest sample are printed and appended
    to `marks` (a single sample depends on where it falls between flushes: ±10 MB)."""
    wall = cpu = 0.0
    window: list[float] = []
    t0, c0 = time.perf_counter(), time.process_time()
    with rec:
        rec.begin(meta)
        for r, f in frames_of(results, frames, n):
            rec.write(r, f)
            if pace:
                wall += time.perf_counter() - t0
                cpu += time.process_time() - c0
                time.sleep(max(0.0, 1.0 / pace - (time.perf_counter() - t0)))
                t0, c0 = time.perf_counter(), time.process_time()
            if every and (r.index + 1) % 10 == 0:
                window.append(rss_mb())
            if every and (r.index + 1) % every == 0 and window:
                low, high = min(window), max(window)
                window.clear()
                if marks is not None:
                    marks.append((low, high))
                print(f"  {r.index + 1:6d} frames: {wall + time.perf_counter() - t0:7.1f} s written, "
                      f"memory {low:4.0f}–{high:4.0f} MB (peak {peak_mb():4.0f})", flush=True)
    return wall + time.perf_counter() - t0, cpu + time.process_time() - c0


def growth(marks: list[tuple[float, float]], step: int) -> str:
    """KB/frame of the windows' lows and highs: least-squares lines through all windows but the first."""
    if len(marks) < 3:
        return "too short to tell"
    at = step * np.arange(2, len(marks) + 1)
    lows, highs = (np.polyfit(at, [m[k] for m in marks[1:]], 1)[0] * 1e3 for k in (0, 1))
    return f"{lows:.2f} KB/frame (lows), {highs:.2f} KB/frame (highs)"


def mcap_indexes(path: Path) -> str:
    """Chunks of an MCAP and the size of its summary (chunk and message-index records grow with the file)."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    chunks = len(summary.chunk_indexes)
    data_end = min(ci.chunk_start_offset + ci.chunk_length + ci.message_index_length
                   for ci in summary.chunk_indexes[-1:])
    return f"{chunks} chunks, summary {(path.stat().st_size - data_end) / 1e6:.2f} MB"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--long", type=int, default=0, help="frames of the long run (18000 = 10 min at 30 fps)")
    ap.add_argument("--pace", type=float, default=0.0, help="space the long run's writes to this frame rate")
    ap.add_argument("--repeat", type=int, default=3,
                    help="write each recorder this many times, print the fastest (shared machines are noisy)")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    scene = render_scene(SceneParams())
    c0 = time.process_time()
    results = track_scene(scene)
    track_ms = 1000 * (time.process_time() - c0) / len(results)
    n, meta = len(results), {"input": "bench", "fps": 30.0}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        def fastest(make_sink) -> tuple[float, float]:
            """(wall s, CPU s) of the fastest of `repeat` writes of the run (each a new recorder)."""
            return min((write(make_sink(), results, scene.frames, n, meta) for _ in range(args.repeat)),
                       key=lambda wc: wc[1])

        for fmt, make in ALONE.items():
            path = out / f"one.{fmt.replace(' ', '_')}"
            wall, cpu = fastest(lambda make=make, path=path: make(path))
            print(f"{fmt:>10}: {path.stat().st_size / n / 1024:7.1f} KiB/frame, "
                  f"{1000 * cpu / n:5.2f} ms/frame CPU, {n / wall:6.0f} frames/s written")
        wall, cpu = fastest(lambda: FanOut(*(make(out / f"all.{fmt}") for fmt, make in MAKERS.items())))
        print(f" all three: {1000 * cpu / n:5.2f} ms/frame CPU, {n / wall:6.0f} frames/s written")
        both = track_ms + 1000 * cpu / n
        print(f"tracking {track_ms:.1f} ms/frame CPU (this scene, once) + all three recorders: "
              f"{both:.1f} ms/frame, {1000 / both:.0f} fps on one core")
        if args.long:
            step = max(1, args.long // 12)
            print(f"long run: {args.long} frames through all three"
                  + (f", paced at {args.pace:g} fps" if args.pace else ""))
            start = rss_mb()
            sink = FanOut(*(make(out / f"long.{fmt}") for fmt, make in MAKERS.items()))
            marks: list[tuple[float, float]] = []
            wall, cpu = write(sink, results, scene.frames, args.long, meta, args.pace, step, marks)
            print(f"  memory growth from frame {2 * step} to {args.long}: {growth(marks, step)} (before the "
                  f"run {start:.0f} MB, peak {peak_mb():.0f} MB with the close); "
                  f"{1000 * cpu / args.long:.2f} ms/frame CPU, {wall:.0f} s")
            sizes = {fmt: (out / f"long.{fmt}").stat().st_size for fmt in MAKERS}
            print("  files: " + ", ".join(f"{k} {v / 1e6:.0f} MB ({v / args.long / 1024:.1f} KiB/frame)"
                                          for k, v in sizes.items()))
            _, messages, _ = complete_prefix(out / "long.rrd")
            print(f"  indexes: rrd {messages} messages (chunks, each with an entry in the footer's manifest, "
                  f"held in memory until close); mcap {mcap_indexes(out / 'long.mcap')}")
            for fmt in ("rrd", "mcap"):
                t0 = time.perf_counter()
                table, _ = read_recording(out / f"long.{fmt}")
                field = read_field(out / f"long.{fmt}", "sigma", args.long // 2)
                print(f"  read back {fmt}: {len(table['frame'])} frames' table and one σ field "
                      f"({field.dtype}) in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
