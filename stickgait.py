"""The `stickgait` console program: the one module that wires tracker, recorders and analysis together."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from importlib.metadata import version
from pathlib import Path

import numpy as np
from tqdm import tqdm

from analysis.options import BANDS
from recorders.base import FanOut
from recorders.images import ImageSink
from recorders.poses_csv import read_poses
from recorders.poses_recorder import PosesRecorder
from tracker import scene as scene_mod
from tracker.errors import InputError
from tracker.figure import CLINICAL_NAMES
from tracker.frontend import FrontEnd, FrontEndParams
from tracker.silhouette import SilhouetteParams
from tracker.sources import FrameSource, estimate_background, load_background, open_source
from tracker.tracking import Tracker, TrackerParams
from tracker.working_scale import apply_working_scale

DEFAULT_OUT = Path("recordings")
DAMAGED_INPUT = 3  # exit status: a damaged video, whose frames before the damage were tracked and recorded
EXIT_STATUS = f"""exit status: 0 done; 2 bad input (a one-line error names the file and the problem);
{DAMAGED_INPUT} the input video is damaged or cut short: the frames before the damage were processed and
recorded, and a warning says how many; 130 interrupted (every frame so far is recorded)."""


def warn(path: Path | str, problem: str) -> None:
    """A one-line warning on stderr about an input that was still processed."""
    print(f"stickgait: warning: {path}: {problem}", file=sys.stderr, flush=True)


def damage_status(source: FrameSource, frames: int) -> int:
    """Warn when the source stopped at damage (it says how many frames were read); the exit status."""
    if source.damage is None:
        return 0
    warn(source.path, f"{source.damage}; the {frames} frames before the damage were processed and kept")
    return DAMAGED_INPUT


def warn_no_person(path: Path, frames: int, lost: int) -> None:
    """Say so when no frame found a person: the run worked, but there is nothing to measure."""
    if frames and lost == frames:
        warn(path, f"no person found: all {frames} frames are lost (is the background an empty view of "
                   "the scene, and does someone walk through it?)")


def make_out_dir(path: Path) -> None:
    """Create the output folder up front, so an unwritable one is a one-line error before any work."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(path, f"cannot create the output folder ({exc.strerror or exc})") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise InputError(path, "the output folder is not writable")


def progress(iterable, total: int | None, desc: str):
    """Progress bar on stderr for long runs (silent when stderr is not a terminal)."""
    return tqdm(iterable, total=total, desc=desc, unit="frame", disable=None, leave=False)


def add_input_arguments(p: argparse.ArgumentParser) -> None:
    """Options shared by the commands that read a video or a folder of frames."""
    p.add_argument("input", type=Path, help="video file or folder of frames")
    p.add_argument("--background", type=Path, help="background image (default: the folder's background.png "
                   "if any, else the median of sampled frames)")
    p.add_argument("--fps", type=float, help="frame rate (default: from the video, scene.json, or 30)")
    p.add_argument("--odd-field", action="store_true", help="keep the first field of interlaced frames")
    p.add_argument("--threshold", type=float, help="fixed difference threshold (default: Otsu)")
    p.add_argument("-k", "--significance", type=float, default=0.5, help="skeleton significance K")
    p.add_argument("--max-frames", type=int, help="stop after this many frames")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder (default: recordings/)")
    p.add_argument("--name", help="run name (default: the input's name)")


def open_input(args: argparse.Namespace):
    """(source, background) for the input options."""
    if args.max_frames is not None and args.max_frames < 1:
        raise InputError(None, f"--max-frames must be at least 1, got {args.max_frames}")
    source = open_source(args.input, args.fps, args.odd_field)
    if args.background is None and source.files and (args.input / "background.png").is_file():
        args.background = args.input / "background.png"  # a rendered scene's own background
    if args.background is not None:
        background = load_background(args.background, source)
    else:
        background = estimate_background(source)
    return source, apply_working_scale(source, background)  # a tall person: shrink frames to the working size


def front_end_params(args: argparse.Namespace, fields: tuple[str, ...] = ("gaussian",)) -> FrontEndParams:
    return FrontEndParams(SilhouetteParams(threshold=args.threshold), k=args.significance, fields=fields)


def run_front_end(source, background, params: FrontEndParams, out_dir: Path, max_frames: int | None) -> int:
    """Run the front end over a source, writing every product as images; returns frames processed."""
    front = FrontEnd(background, params)
    sink = ImageSink(out_dir)
    total = source.frame_count if max_frames is None else min(max_frames, source.frame_count or max_frames)
    for i, frame in progress(source, total, "front end"):
        if max_frames is not None and i >= max_frames:
            break
        sink.write(i, frame, front.process(frame))
    return sink.frames


def read_init(path: Path, scale: float) -> np.ndarray:
    """Node positions (11, 2) in working pixels from an init file {"nodes": [[x, y] × 11]} in input pixels."""
    try:
        nodes = np.asarray(json.loads(path.read_text())["nodes"], dtype=float)
    except FileNotFoundError:
        raise InputError(path, "no such file") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(path, f"not an init file ({{\"nodes\": [[x, y] x 11]}} expected): {exc}") from None
    if nodes.shape != (11, 2) or not np.isfinite(nodes).all():
        raise InputError(path, f"init file needs 11 finite [x, y] nodes, got shape {nodes.shape}")
    return nodes / scale


FORMATS = ("rrd", "mcap", "csv")


def recorder_paths(out_dir: Path, name: str, formats: tuple[str, ...]) -> dict[str, Path]:
    """Where each recording of a run goes: <out>/<name>.rrd, .mcap, .poses.csv."""
    suffix = {"rrd": ".rrd", "mcap": ".mcap", "csv": ".poses.csv"}
    return {f: out_dir / f"{name}{suffix[f]}" for f in formats}


LIVE_FLUSH = 3  # frames


def open_recorders(paths: dict[str, Path], scale: float, live: dict | None = None) -> FanOut:
    """One recorder per requested format, fanned out; live: RerunRecorder's serve/connect options."""
    from recorders.mcap_sink import McapRecorder
    from recorders.rerun_sink import RerunRecorder

    # Live: a second stream sends every LIVE_FLUSH frames so the viewer follows the run; the file is written
    # after 1, 2, 4, 8, 16, then every 30 s of video (few chunks: their footer entries are held until close).
    live = {**live, "live_every": LIVE_FLUSH} if live else {}
    make = {"rrd": lambda p: RerunRecorder(p, **live), "mcap": McapRecorder,
            "csv": lambda p: PosesRecorder(p, scale)}
    recorders = [make[f](p) for f, p in paths.items()]
    for r in recorders:
        if getattr(r, "viewer_url", None):
            print(f"live view: {r.viewer_url}", flush=True)
    return FanOut(*recorders)


def run_meta(source: FrameSource, params: TrackerParams) -> dict:
    """The run's metadata, given to every recorder once."""
    return {"input": str(source.path), "frame_size": list(source.size), "input_size": list(source.raw_size),
            "scale": source.scale, "fps": source.fps, "configuration": dataclasses.asdict(params),
            "stickgait_version": version("stickgait")}


class StopRequest:
    """Ctrl-C and SIGTERM ask the run to stop at the next frame boundary, so no frame is half-recorded;
    a second signal stops at once."""

    def __init__(self) -> None:
        self.requested = False
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def check(self) -> None:
        """Raise KeyboardInterrupt if a stop was requested."""
        if self.requested:
            raise KeyboardInterrupt


def track_source(source: FrameSource, background, params: TrackerParams, paths: dict[str, Path],
                 init: np.ndarray | None = None, direction: int | None = None,
                 max_frames: int | None = None, live: dict | None = None) -> Counter:
    """Track every frame of a source into the recordings; returns the count of each status.

    The tracker holds results while it weighs hypotheses, so frames wait here until their result is
    final. Interrupted, every frame already tracked is still recorded and the files are closed."""
    tracker = Tracker(background, source.fps, params, init_nodes=init, direction=direction)
    counts: Counter = Counter()
    total = source.frame_count if max_frames is None else min(max_frames, source.frame_count or max_frames)
    waiting: dict[int, np.ndarray] = {}
    stop = StopRequest()

    def frames():
        for i, frame in progress(source, total, "tracking"):
            if max_frames is not None and i >= max_frames:
                return
            stop.check()
            waiting[i] = frame
            yield frame

    with open_recorders(paths, source.scale, live) as sink:
        sink.begin(run_meta(source, params))

        def record(result) -> None:
            sink.write(result, waiting.pop(result.index))
            counts[result.status] += 1

        try:
            for result in tracker.run(frames()):
                record(result)
        except KeyboardInterrupt:
            for result in tracker.finish():
                if result.index in waiting:
                    record(result)
            raise
    stop.check()  # a signal while the files were being closed (e.g. before --serve keeps serving)
    return counts


def status_summary(counts: Counter) -> str:
    return ", ".join(f"{counts.get(s, 0)} {s}" for s in ("ok", "low_confidence", "lost"))


def cmd_track(args: argparse.Namespace) -> int:
    source, background = open_input(args)
    init = read_init(args.init, source.scale) if args.init else None
    if not args.length_cost >= 0:
        raise InputError(None, f"--length-cost must be 0 or more, not {args.length_cost}")
    params = TrackerParams(front=front_end_params(args), field=args.field, predictor=args.predictor,
                           leg_plausibility=args.leg_plausibility, length_cost=args.length_cost,
                           person_lengths=args.person_lengths)
    name = args.name or args.input.stem
    formats = tuple(f for f in FORMATS if not getattr(args, f"no_{f}"))
    if not formats:
        raise InputError(None, "every recording is switched off (--no-rrd --no-mcap --no-csv)")
    paths = recorder_paths(args.out, name, formats)
    make_out_dir(args.out)
    direction = {"auto": None, "right": 1, "left": -1}[args.direction]
    live = {}
    if args.serve or args.connect:
        if "rrd" not in formats:
            raise InputError(None, "--serve and --connect stream the Rerun recording: drop --no-rrd")
        live = {"serve": (args.grpc_port, args.web_port) if args.serve else None, "connect": args.connect}
    if args.rrd_segment_minutes is not None:  # RerunRecorder's option, passed with the live ones
        if not args.rrd_segment_minutes >= 0:
            raise InputError(None, f"--rrd-segment-minutes must be 0 or more, not {args.rrd_segment_minutes}")
        live["segment_minutes"] = args.rrd_segment_minutes or None
    counts = track_source(source, background, params, paths, init, direction, args.max_frames, live)
    n = sum(counts.values())
    print(f"{n} frames ({status_summary(counts)}):")
    from recorders.readers import recording_files

    for f, path in paths.items():
        more = recording_files(path)[1:] if f == "rrd" else []
        print(f"  {path}" + (f" (+ {len(more)} segments {more[0].name} … {more[-1].name})" if more else ""))
    warn_no_person(args.input, n, counts["lost"])
    status = damage_status(source, n)
    if args.serve:
        print("still serving the live view (Ctrl-C to stop)", flush=True)
        signal.signal(signal.SIGTERM, signal.default_int_handler)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        while True:
            time.sleep(3600)
    return status


def cmd_inspect(args: argparse.Namespace) -> int:
    import warnings

    from recorders.readers import list_streams, read_recording

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        table, meta = read_recording(args.recording)
    frames = table["frame"]
    statuses = Counter(table["status"])
    span = f"{table['time_s'][0]:.3f}–{table['time_s'][-1]:.3f} s" if len(frames) else "empty"
    segments = meta.get("segments", [])  # a .rrd written as several files
    size = sum(s["bytes"] for s in segments) or args.recording.stat().st_size
    print(f"{args.recording}: {size / 1e6:.2f} MB, {len(frames)} frames, {span}")
    print(f"  status: {status_summary(statuses)}")
    complete = meta.get("complete", True)
    if complete:
        print("  complete: yes")
    else:  # a killed writer: the frames before the damage were read, the warning says why
        why = "; ".join(str(w.message) for w in caught)
        print(f"  complete: no: incomplete, {meta.get('frames_read', len(frames))} frames recovered ({why})")
    if segments:
        print(f"  {len(segments)} segment files:")
    for s in segments:
        held = f"frames {s['first_frame']}–{s['last_frame']}" if s["frames"] else "no frame"
        print(f"    {s['file']}: {held} ({s['frames']}), {s['bytes'] / 1e6:.2f} MB, "
              f"complete: {'yes' if s['complete'] else 'no'}")
    for key in ("input", "fps", "frame_size", "stickgait_version"):
        if key in meta:
            print(f"  {key}: {meta[key]}")
    if complete and args.recording.suffix.lower() in (".mcap", ".rrd"):
        unit = "messages" if args.recording.suffix.lower() == ".mcap" else "chunks"
        streams = list_streams(args.recording)
        print(f"  {len(streams)} {'topics' if unit == 'messages' else 'entities'} ({unit}):")
        for name, count in streams.items():
            print(f"    {name}  {count}")
    return 0


def rerun_cli() -> str:
    """The rerun viewer/CLI binary shipped in the rerun-sdk wheel."""
    found = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if not Path(found).exists():
        raise InputError(None, "the rerun viewer is not installed (pip install rerun-sdk)")
    return found


def cmd_view(args: argparse.Namespace) -> int:
    from recorders.readers import read_recording, recording_files

    if args.recording.suffix.lower() not in (".rrd", ".mcap"):
        raise InputError(args.recording, "the viewer opens .rrd and .mcap recordings")
    read_recording(args.recording)  # a damaged file gets its one-line error here, not in the viewer
    # The page must be told where the data is, or it opens on its welcome screen.
    url = f"http://127.0.0.1:{args.web_port}/?url=rerun%2Bhttp://127.0.0.1:{args.grpc_port}/proxy"
    print(f"serving {args.recording} to the web viewer at {url} (Ctrl-C to stop)", flush=True)
    cmd = [rerun_cli(), "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(args.web_port),
           "--port", str(args.grpc_port), *map(str, recording_files(args.recording))]  # every segment
    def stop(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)  # so the viewer is stopped with us, never left behind
    # Its own process group: the `rerun` entry point is a wrapper that starts the real binary.
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        return proc.wait()
    except KeyboardInterrupt:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=10)
        raise


def cmd_scene(args: argparse.Namespace) -> int:
    params = scene_mod.params_from_args(args)
    scene = scene_mod.render_scene(params)
    scene_mod.write_scene(scene, args.out_dir)
    print(f"wrote {len(scene.frames)} frames, background.png, truth.csv, events.csv and masks/ "
          f"to {args.out_dir}")
    return 0


def cmd_frontend(args: argparse.Namespace) -> int:
    source, background = open_input(args)
    name = args.name or args.input.stem
    out_dir = args.out / f"{name}_frontend"
    make_out_dir(out_dir)
    n = run_front_end(source, background, front_end_params(args), out_dir, args.max_frames)
    print(f"{n} frames: front-end products (silhouette, skeleton, sigma, potential) in {out_dir}/")
    return damage_status(source, n)


def cmd_demo(args: argparse.Namespace) -> int:
    root = args.out / "demo"
    scene_dir = root / "scene"
    scene = scene_mod.render_scene(scene_mod.SceneParams())
    scene_mod.write_scene(scene, scene_dir)
    source = open_source(scene_dir)
    background = load_background(scene_dir / "background.png", source)
    paths = recorder_paths(root, "demo", FORMATS)
    counts = track_source(source, background, TrackerParams(), paths)
    print(f"rendered walking scene, {len(scene.frames)} frames with exact ground truth: {scene_dir}/")
    print(f"tracked ({status_summary(counts)}):")
    print(f"  {paths['rrd']}  (Rerun: every product on frame and video_time timelines)")
    print(f"  {paths['mcap']}  (MCAP: the same, full precision, opens in Foxglove)")
    print(f"  {paths['csv']}  (the poses table)")
    poses = read_poses(paths["csv"])
    fitted = np.stack([poses[k] for k in CLINICAL_NAMES[:4]], axis=1)
    true = np.stack([scene.truth[k] for k in CLINICAL_NAMES[:4]], axis=1)
    if np.nanmean(np.abs(fitted[:, [2, 3, 0, 1]] - true)) < np.nanmean(np.abs(fitted - true)):
        fitted = fitted[:, [2, 3, 0, 1]]  # which tracked leg is called "a" is arbitrary
    mae = np.nanmean(np.abs(fitted - true), axis=0)
    print("mean absolute error against the truth: " + ", ".join(
        f"{name} {err:.1f} deg" for name, err in zip(CLINICAL_NAMES[:4], mae, strict=True)))
    if args.images:
        n = run_front_end(source, background, FrontEndParams(), root / "frontend", None)
        print(f"front-end products of {n} frames (silhouette, skeleton, sigma, potential): "
              f"{root / 'frontend'}/")
    report = report_of(paths["rrd"], None, None, True)
    print_report(report)
    print("open them:")
    print(f"  {report.paths.html}: in a web browser")
    print(f"  stickgait view {paths['rrd']}: the Rerun web viewer (the gait-cycle tab uses the "
          "gait_cycle_pct timeline)")
    print(f"  {paths['mcap']}: in Foxglove (app.foxglove.dev or the desktop app: Open local file)")
    return 0


def analysis_options(args: argparse.Namespace):
    """AnalysisOptions from the report options; a bad value is a one-line error."""
    from analysis.options import AnalysisOptions

    for flag, value, what in (("--height", args.height, "metres"), ("--px-per-m", args.px_per_m, "pixels"),
                              ("--cutoff", args.cutoff, "Hz")):
        if value is not None and not value > 0:
            raise InputError(None, f"{flag} must be a positive number of {what}, got {value:g}")
    try:
        return AnalysisOptions(cutoff_hz=args.cutoff, subject_height_m=args.height, px_per_m=args.px_per_m,
                               normal_band=args.band)
    except ValueError as exc:
        raise InputError(None, str(exc)) from None


def report_of(recording: Path, out: Path | None, options, update_rrd: bool):
    """Analyse a recording and write its report (analysis.report.make_report)."""
    from analysis.report import make_report

    if out is not None:
        make_out_dir(out if out.is_dir() or str(out).endswith("/") else out.parent)
    return make_report(recording, out, options, update_rrd)


def print_report(result) -> None:
    """Where each report output went, and the analysis' messages."""
    p, ga = result.paths, result.analysis
    q = ga.quality
    print(f"gait report of {ga.source}: {q.get('frames', 0)} frames, {q.get('cycles_used', 0)} gait cycles "
          f"used, {q.get('cycles_excluded', 0)} excluded")
    print(f"  {p.html}  (the report: open in a web browser; self-contained)")
    print(f"  {p.json}  (every number)")
    print(f"  {p.figures}/  (the figures as PNG and SVG)")
    print(f"  {p.contact}  (contact sheet{': ' + result.contact_note if result.contact_note else ''})")
    if result.rrd is not None:
        print(f"  {result.rrd}  (gait-cycle curves added on the gait_cycle_pct timeline)")
    elif result.rrd_note:
        print(f"  note: {result.rrd_note}")
    for m in ga.messages:
        print(f"  note: {m}")


def cmd_report(args: argparse.Namespace) -> int:
    import warnings

    options = analysis_options(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = report_of(args.recording, args.out, options, not args.no_rrd)
    for w in caught:  # e.g. an incomplete recording read up to its damage: one line each
        if issubclass(w.category, UserWarning):
            print(f"stickgait: warning: {w.message}", file=sys.stderr, flush=True)
    print_report(result)
    q = result.analysis.quality
    warn_no_person(args.recording, q.get("frames", 0), q.get("lost", 0))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="stickgait", description=__doc__, epilog=EXIT_STATUS)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("demo", help="render the bundled walking scene, track it and write its gait report")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder (default: recordings/)")
    p.add_argument("--images", action="store_true", help="also write the front-end products as images")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("scene", help="render a walking scene with exact ground truth")
    scene_mod.add_scene_arguments(p)
    p.set_defaults(func=cmd_scene)

    p = sub.add_parser("track", help="track the stick figure through a video or a folder of frames")
    add_input_arguments(p)
    p.add_argument("--init", type=Path, help='JSON file {"nodes": [[x, y] x 11]} placing the first figure')
    p.add_argument("--field", choices=("gaussian", "squared"), default="gaussian",
                   help="potential the DP minimises: Eq. 3.4 (default) or Eq. 3.3")
    p.add_argument("--predictor", choices=("none", "adaptive", "fixed"), default="none",
                   help="angle predictor: none, search around the last figure (default: fewer leg swaps "
                        "measured); the paper's adaptive LMS; or fixed a=(2,-1)")
    p.add_argument("--length-cost", type=float, default=0.0, metavar="W",
                   help="cost of a stick leaving its held length, per px, × W × the low-confidence potential "
                        "(default 0: off; 1 removes the hip/knee bias on rendered scenes)")
    p.add_argument("--person-lengths", action="store_true",
                   help="hold stick lengths measured on the first second's confident fits instead of "
                        "average proportions × the height (default: off)")
    p.add_argument("--direction", choices=("auto", "right", "left"), default="auto",
                   help="walking direction (default: found from the motion)")
    p.add_argument("--leg-plausibility", action=argparse.BooleanOptionalAction, default=True,
                   help="costs for shanks along thick foreground, flat shanks or ankles risen beyond "
                        "walking's reach: keeps legs off a dog at the feet (default: on)")
    for f, what in (("rrd", "the Rerun recording"), ("mcap", "the MCAP archive"), ("csv", "the poses table")):
        p.add_argument(f"--no-{f}", action="store_true", help=f"do not write {what}")
    p.add_argument("--serve", action="store_true", help="also stream live to a web viewer on 127.0.0.1")
    p.add_argument("--web-port", type=int, default=9090, help="--serve: HTTP port of the web viewer")
    p.add_argument("--grpc-port", type=int, default=9876, help="--serve: port of the data server")
    p.add_argument("--connect", metavar="URL", help="also stream to a running viewer, e.g. "
                   "rerun+http://127.0.0.1:9876/proxy")
    p.add_argument("--rrd-segment-minutes", type=float, metavar="M",
                   help="start a new .rrd segment file (<name>.part002.rrd, …) after every M minutes of "
                        "video, so memory does not grow with the run (default 5; 0: one file)")
    p.set_defaults(func=cmd_track)

    p = sub.add_parser("inspect", help="frames, time span, status counts and completeness of a recording")
    p.add_argument("recording", type=Path, help=".mcap, .rrd or .poses.csv")
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser("report", help="gait report of a recording: HTML page, JSON, figures, contact sheet")
    p.add_argument("recording", type=Path, help=".mcap, .rrd or .poses.csv")
    p.add_argument("--out", type=Path, help="the HTML file (default: <name>.report.html beside the "
                   "recording; the JSON, figures and contact sheet go beside it)")
    scale = p.add_mutually_exclusive_group()
    scale.add_argument("--height", type=float, metavar="M", help="subject's standing height in metres: "
                       "stride length and speed in metres")
    scale.add_argument("--px-per-m", type=float, metavar="S", help="pixels per metre in the walking plane")
    p.add_argument("--band", default="auto", choices=("auto", *BANDS),
                   help="speed band of the normal reference (Schwartz 2008; default: chosen from the gait)")
    p.add_argument("--cutoff", type=float, default=6.0, metavar="HZ",
                   help="low-pass cut-off of the angles and nodes (default 6 Hz)")
    p.add_argument("--no-rrd", action="store_true", help="do not add the gait-cycle curves to the run's .rrd")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("view", help="serve a recording to the Rerun web viewer on this machine")
    p.add_argument("recording", type=Path, help=".rrd or .mcap")
    p.add_argument("--web-port", type=int, default=9090, help="HTTP port of the web viewer (default 9090)")
    p.add_argument("--grpc-port", type=int, default=9876, help="port of the data server (default 9876)")
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("frontend", help="silhouette, skeleton, σ and potential of every frame, as images")
    add_input_arguments(p)
    p.set_defaults(func=cmd_frontend)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except InputError as exc:
        print(f"stickgait: error: {exc}", file=sys.stderr)
    except OSError as exc:
        where = exc.filename if exc.filename is not None else ""
        print(f"stickgait: error: {where}{': ' if where else ''}{exc.strerror or exc}", file=sys.stderr)
    except KeyboardInterrupt:
        print("stickgait: interrupted", file=sys.stderr)
        return 130
    return 2


if __name__ == "__main__":
    sys.exit(main())
