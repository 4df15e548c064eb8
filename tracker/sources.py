"""Frame sources: a video file or a folder of images, with their frame rate and optional odd-field extraction.

Odd-field extraction keeps the lines 0, 2, 4, … of each frame (the first field of interlaced video, as
the paper did) and averages pairs of columns, so the working frame keeps square pixels at half the
input size; ``scale`` (2) maps working pixels back to input pixels.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .errors import InputError

# FFmpeg's own messages ("moov atom not found", …) would follow our one-line errors on stderr.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".webp"})
DEFAULT_FPS = 30.0
# FFmpeg only: OpenCV's fallback readers (its own MJPEG/AVI parser, image sequences) print their complaints
# about a damaged file straight to stderr, and read nothing FFmpeg cannot.
VIDEO_BACKEND = cv2.CAP_FFMPEG
# Frame rates outside this range are damage, not video: at 1e5 fps and below 0.01 fps frame times no longer
# fit the recordings' nanosecond clocks over a long run.
MIN_FPS, MAX_FPS = 0.01, 1e5


def natural_key(name: str) -> list:
    """Sort key that orders 'f2' before 'f10'."""
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", name)]


def odd_field(image: np.ndarray) -> np.ndarray:
    """First field of an interlaced frame at square pixels: rows 0, 2, …; pairs of columns averaged."""
    rows = image[0::2]
    w = rows.shape[1] // 2 * 2
    pairs = rows[:, :w].astype(np.uint16)
    return ((pairs[:, 0::2] + pairs[:, 1::2] + 1) // 2).astype(image.dtype)


def read_image(path: Path) -> np.ndarray:
    """Read an image file as uint8 (gray or BGR), or raise InputError."""
    if not path.is_file():
        raise InputError(path, "no such file")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None or image.size == 0:
        raise InputError(path, "not a readable image")
    if image.dtype != np.uint8:
        image = cv2.convertScaleAbs(image, alpha=255.0 / max(1, int(image.max())))
    if image.ndim == 3 and image.shape[2] == 4:
        image = image[:, :, :3]
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    return image


@dataclass
class FrameSource:
    """Frames of one input with their rate; iterate to get (index, uint8 frame) pairs."""

    path: Path
    fps: float
    raw_size: tuple[int, int]  # input (width, height)
    frame_count: int | None  # frames announced by the container/folder (None if unknown)
    odd_field: bool = False
    files: list[Path] = field(default_factory=list)
    # Set by reading a video to its end: why it stopped before its announced frame count (None if it did not).
    damage: str | None = None
    # Frames are shrunk by this factor after field extraction (tracker.working_scale chooses it: a person
    # much taller than the tracker needs costs time and gains nothing).
    working_scale: float = 1.0

    @property
    def field_size(self) -> tuple[int, int]:
        """(width, height) after field extraction, before the working scale."""
        w, h = self.raw_size
        return (w // 2, (h + 1) // 2) if self.odd_field else (w, h)

    @property
    def size(self) -> tuple[int, int]:
        """Working (width, height), after field extraction and the working scale."""
        w, h = self.field_size
        if self.working_scale == 1.0:
            return w, h
        return max(1, round(w / self.working_scale)), max(1, round(h / self.working_scale))

    @property
    def scale(self) -> float:
        """Input pixels per working pixel."""
        return (2.0 if self.odd_field else 1.0) * self.working_scale

    def shrink(self, image: np.ndarray) -> np.ndarray:
        """A field-extracted image at the working scale (area averaging)."""
        if self.working_scale == 1.0:
            return image
        return cv2.resize(image, self.size, interpolation=cv2.INTER_AREA)

    @property
    def is_video(self) -> bool:
        return not self.files

    def prepare(self, image: np.ndarray) -> np.ndarray:
        """Apply the source's field extraction and working scale to a raw input frame (also used for the
        background)."""
        return self.shrink(odd_field(image) if self.odd_field else image)

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        return self._iter_video() if self.is_video else self._iter_files()

    def _iter_files(self) -> Iterator[tuple[int, np.ndarray]]:
        first_shape = None
        for i, f in enumerate(self.files):
            image = read_image(f)
            if first_shape is None:
                first_shape = image.shape
            elif image.shape[:2] != first_shape[:2]:
                h0, w0 = first_shape[:2]
                size = f"{image.shape[1]}x{image.shape[0]}"
                raise InputError(f, f"frame size {size} differs from the first frame's {w0}x{h0}")
            elif image.shape != first_shape:
                kinds = colours(image.shape), colours(first_shape)
                raise InputError(f, "frame is {} but the first frame is {}".format(*kinds))
            yield i, self.prepare(image)

    def _iter_video(self) -> Iterator[tuple[int, np.ndarray]]:
        """Frames until the video ends. One that ends before its announced frame count is damaged: the
        frames before the damage are still given, and `damage` says what happened. Each frame is held back
        until the next one decodes, because FFmpeg decodes the frame that a cut goes through as far as its
        bytes go: that last frame is dropped. (FFmpeg scales a frame of another size to the first's.)"""
        self.damage = None
        with opencv_quiet():
            cap = cv2.VideoCapture(str(self.path), VIDEO_BACKEND)
        try:
            held, n = None, 0  # n frames decoded, the last of them held
            while True:
                with opencv_quiet():
                    ok, image = cap.read()
                if not ok or image is None:
                    break
                if held is not None:
                    yield n - 1, held
                held, n = self.prepare(image), n + 1
            if self.frame_count and n < self.frame_count:
                self.damage = (f"damaged or cut short: it stops at frame {n - 1} of the {self.frame_count} "
                               "it announces (that frame, decoded up to the damage, is dropped)" if n else
                               f"damaged: none of the {self.frame_count} frames it announces decodes")
                held = None
            if held is not None:
                yield n - 1, held
        finally:
            cap.release()


@contextmanager
def opencv_quiet() -> Iterator[None]:
    """OpenCV's own log off while it opens or decodes a video: it would tell of a damaged file on stderr
    in its words, where stickgait tells once, as an InputError or a damage warning."""
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    try:
        yield
    finally:
        cv2.utils.logging.setLogLevel(level)


def colours(shape: tuple[int, ...]) -> str:
    """'colour' or 'gray' for an image shape."""
    return "colour" if len(shape) == 3 else "gray"


def _folder_fps(folder: Path) -> float | None:
    """Frame rate stored beside rendered frames (scene.json), if any."""
    meta = folder / "scene.json"
    try:
        fps = float(json.loads(meta.read_text())["fps"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return fps if fps > 0 else None


def open_source(path: str | Path, fps: float | None = None, odd: bool = False) -> FrameSource:
    """Open a video file or a folder of images; fps given here overrides the one found in the input."""
    path = Path(path)
    if fps is not None and not MIN_FPS <= fps <= MAX_FPS:
        raise InputError(path, f"frame rate must be between {MIN_FPS:g} and {MAX_FPS:g} frames/s, got {fps}")
    if path.is_dir():
        files = sorted((p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()),
                       key=lambda p: natural_key(p.name))
        files = [p for p in files if p.stem != "background"]
        if not files:
            raise InputError(path, "folder holds no images")
        first = read_image(files[0])
        h, w = first.shape[:2]
        src = FrameSource(path, fps or _folder_fps(path) or DEFAULT_FPS, (w, h), len(files), odd, files)
    elif path.is_file():
        if path.suffix.lower() in IMAGE_SUFFIXES:
            raise InputError(path, "is a single image; give a video file or the folder of frames")
        with opencv_quiet():
            cap = cv2.VideoCapture(str(path), VIDEO_BACKEND)
            try:
                ok, first = cap.read() if cap.isOpened() else (False, None)
                video_fps = cap.get(cv2.CAP_PROP_FPS) if ok else 0.0
                count = cap.get(cv2.CAP_PROP_FRAME_COUNT) if ok else 0.0
            finally:
                cap.release()
        if not ok or first is None:
            raise InputError(path, unreadable_video(path))
        h, w = first.shape[:2]
        video_fps = video_fps if MIN_FPS <= video_fps <= MAX_FPS else DEFAULT_FPS  # absurd: damaged header
        count = int(count) if 0 < count < 2**62 else None  # nan or absurd: unknown
        src = FrameSource(path, fps or video_fps, (w, h), count, odd)
    else:
        raise InputError(path, "no such file or folder")
    if odd and (h < 4 or w < 4):
        raise InputError(path, "frames too small for odd-field extraction")
    return src


def unreadable_video(path: Path) -> str:
    """Why a file no frame can be read from is not a video, as far as the file itself tells."""
    size = path.stat().st_size
    if size == 0:
        return "not a readable video (the file is empty)"
    if mp4_without_index(path, size):
        return "not a readable video (an MP4 cut short: its index, the moov atom, is missing)"
    return "not a readable video"


def mp4_without_index(path: Path, size: int) -> bool:
    """An MP4/QuickTime file (it starts with 'ftyp') whose top-level atoms hold no 'moov', the index
    most writers put last: what a cut-off recording looks like. Reads the atom headers only."""
    with open(path, "rb") as f:
        if f.read(8)[4:] != b"ftyp":
            return False
        pos = 0
        while pos + 8 <= size:
            f.seek(pos)
            head = f.read(16)
            length, kind = int.from_bytes(head[:4], "big"), head[4:8]
            if kind == b"moov":
                return False
            if length == 1 and len(head) == 16:
                length = int.from_bytes(head[8:16], "big")  # 64-bit atom size
            if length < 8:
                break
            pos += length
    return True


def load_background(path: str | Path, source: FrameSource) -> np.ndarray:
    """Read a background image and check it matches the source's frames."""
    path = Path(path)
    image = read_image(path)
    raw_w, raw_h = source.raw_size
    h, w = image.shape[:2]
    if (w, h) != (raw_w, raw_h):
        raise InputError(path, f"background is {w}x{h} but the frames of {source.path} are {raw_w}x{raw_h}")
    return source.prepare(image)


def estimate_background(source: FrameSource, samples: int = 50) -> np.ndarray:
    """Per-pixel median of up to `samples` frames spread evenly over the source (the person moves)."""
    count = source.frame_count or 0
    stride = max(1, count // samples) if count else 1
    picked = []
    for i, frame in source:
        if i % stride == 0:
            picked.append(frame)
            if not count and len(picked) >= samples:
                break
    if not picked:
        why = f"; {source.damage}" if source.damage else ""
        raise InputError(source.path, f"no frame could be read{why}")
    return np.median(np.stack(picked), axis=0).astype(np.uint8)
