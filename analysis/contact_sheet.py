"""Contact sheet: a grid of evenly sampled frames with the fitted stick figure drawn on each (issue #6).

Frames come from the recording itself (`recorders.readers.read_fields(path, 'frame', frames)`, .mcap/.rrd);
a .poses.csv holds none, so its figures are drawn on a blank canvas and the sheet says so. Each tile is
a fixed window around the figure (sized from the tracked body height, so the person fills it whatever
the video size), labelled with frame, time and status; legs in the report's leg colours.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from analysis.plots import BODY_COLOUR, LEG_COLOURS, LEG_NODES, body_height_px
from recorders.readers import kind, read_field, read_fields
from tracker.errors import InputError
from tracker.figure import STICKS

if TYPE_CHECKING:
    from analysis.gait import GaitAnalysis

TILE_H = 200  # px height of one tile
STATUS_BGR = {"ok": (90, 200, 90), "low_confidence": (0, 170, 230), "lost": (50, 50, 220),
              "missing": (160, 120, 120)}
HEADER_H = 62  # title, leg colours, and the note when there is one
GAP = 4  # px between tiles


def bgr(hex_colour: str) -> tuple[int, int, int]:
    """'#RRGGBB' → (B, G, R)."""
    h = hex_colour.lstrip("#")
    return int(h[4:6], 16), int(h[2:4], 16), int(h[0:2], 16)


def sample_rows(n: int, max_tiles: int = 20, min_tiles: int = 12) -> np.ndarray:
    """Up to max_tiles row indices spread evenly over n rows (all rows when n ≤ max_tiles)."""
    if n <= max_tiles:
        return np.arange(n)
    count = max(min_tiles, max_tiles)
    return np.unique(np.round(np.linspace(0, n - 1, count)).astype(int))


def window(centre: np.ndarray, size: tuple[int, int], bounds: tuple[int, int]) -> tuple[int, int, int, int]:
    """(x0, y0, w, h) of a size (w, h) window around centre, shifted to lie inside bounds (w, h)."""
    w, h = min(size[0], bounds[0]), min(size[1], bounds[1])
    x0 = int(np.clip(round(centre[0] - w / 2), 0, bounds[0] - w))
    y0 = int(np.clip(round(centre[1] - h / 2), 0, bounds[1] - h))
    return x0, y0, w, h


def draw_figure(tile: np.ndarray, pts: np.ndarray, status: str, on_frame: bool) -> None:
    """Sticks of one figure (tile pixels), legs in their colours, outlined for contrast on video."""
    if not np.isfinite(pts).all():
        return
    body = (255, 255, 255) if on_frame else bgr(BODY_COLOUR)
    thick = 2 if status == "ok" else 1
    p = np.round(pts * 16).astype(np.int32)  # 4 fractional bits for cv2's sub-pixel drawing
    for parent, child in STICKS:
        leg = next((g for g, ns in LEG_NODES.items() if child in ns), None)
        colour = bgr(LEG_COLOURS[leg]) if leg else body
        a, b = tuple(p[parent]), tuple(p[child])
        if on_frame:
            cv2.line(tile, a, b, (0, 0, 0), thick + 2, cv2.LINE_AA, shift=4)
        cv2.line(tile, a, b, colour, thick, cv2.LINE_AA, shift=4)
    r = max(2, int(round(0.35 * np.linalg.norm(pts[1] - pts[0]))))
    cv2.circle(tile, (int(round(pts[0, 0])), int(round(pts[0, 1]))), r, body, thick, cv2.LINE_AA)


def label(tile: np.ndarray, text: str, top: bool, colour=(255, 255, 255)) -> None:
    """Text on a dark band across the top or bottom of a tile (readable on any frame)."""
    y0 = 0 if top else tile.shape[0] - 17
    band = tile[y0:y0 + 17]
    band[:] = (band * 0.35).astype(np.uint8)
    cv2.putText(tile, text, (5, y0 + 12), cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv2.LINE_AA)


def read_frames(recording: Path, frames: list[int]) -> dict[int, np.ndarray]:
    """The frame images of `frames` the recording holds, read in one pass; a damaged recording frame by
    frame instead, so the frames its damage spares still show."""
    try:
        return read_fields(recording, "frame", frames)
    except InputError:
        images = {}
        for f in frames:
            try:
                images[f] = read_field(recording, "frame", f)
            except InputError:
                pass
        return images


def contact_sheet(ga: GaitAnalysis, recording: str | Path, max_tiles: int = 20,
                  columns: int = 5) -> tuple[np.ndarray, str | None]:
    """(BGR image of the sheet, note or None): sampled frames of `recording` with ga's fitted figures."""
    recording = Path(recording)
    nodes = np.asarray(ga.nodes, dtype=float)
    status = np.asarray(ga.status).astype(str)
    rows = sample_rows(len(nodes), max_tiles)
    has_frames = kind(recording) in ("mcap", "rrd")
    note = None if has_frames else "a poses table holds no video frames: figures on a blank canvas"
    h_px = body_height_px(nodes)
    tracked = np.isfinite(nodes).all(axis=(1, 2))
    if not np.isfinite(h_px):
        h_px = 100.0
    size = (int(round(1.3 * h_px)), int(round(1.5 * h_px)))  # a walking figure, arms and stride included
    size_meta = ga.meta.get("input_size")
    input_size = tuple(int(v) for v in size_meta) if size_meta else None
    images: dict[int, np.ndarray | None] = {}
    read = read_frames(recording, [int(ga.frame[i]) for i in rows]) if has_frames else {}
    for i in rows:
        image = read.get(int(ga.frame[i]))  # None: e.g. a frame the recording lost, the tile says so
        if has_frames:
            if image is not None and image.ndim == 2:
                image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
            if image is not None and input_size is not None and tuple(image.shape[1::-1]) != input_size:
                image = cv2.resize(image, input_size)  # logged at the working resolution; nodes are input px
        images[int(i)] = image
    if has_frames and all(v is None for v in images.values()):
        note = "no video frame could be read from this recording: figures on a blank canvas"
    frame_sizes = [im.shape[1::-1] for im in images.values() if im is not None]
    if frame_sizes:
        bounds = frame_sizes[0]
    else:
        finite = nodes[tracked].reshape(-1, 2) if tracked.any() else np.zeros((1, 2))
        bounds = (int(np.ceil(finite[:, 0].max() + h_px)), int(np.ceil(finite[:, 1].max() + h_px)))
    last_centre = np.array([bounds[0] / 2, bounds[1] / 2])
    tiles = []
    for i in rows:
        pts = nodes[i]
        if np.isfinite(pts).all():
            last_centre = np.array([pts[6, 0], 0.5 * (pts[0, 1] + np.max(pts[[9, 10], 1]))])
        x0, y0, w, h = window(last_centre, size, bounds)
        image = images[int(i)]
        if image is not None:
            crop = image[y0:y0 + h, x0:x0 + w]
        else:
            crop = np.full((h, w, 3), 250 if not has_frames else 205, np.uint8)
        s = TILE_H / h
        tile = cv2.resize(crop, (int(round(w * s)), TILE_H), interpolation=cv2.INTER_AREA if s < 1
                          else cv2.INTER_LINEAR)
        draw_figure(tile, (pts - [x0, y0]) * s, status[i], image is not None)
        st = status[i]
        colour = STATUS_BGR.get(st, (128, 128, 128))
        if st != "ok":
            cv2.rectangle(tile, (0, 0), (tile.shape[1] - 1, TILE_H - 1), colour, 3)
        label(tile, f"frame {int(ga.frame[i])}   {ga.time_s[i]:.2f} s", True)
        missing = "  (no frame image)" if has_frames and image is None else ""
        label(tile, st.replace("_", " ") + missing, False, tuple(min(255, c + 60) for c in colour))
        tiles.append(tile)
    return assemble(tiles, columns, recording.name, len(nodes), note), note


def assemble(tiles: list[np.ndarray], columns: int, name: str, n_frames: int, note: str | None) -> np.ndarray:
    """The tiles on a grid under a header naming the recording, the sampling and the leg colours."""
    gap = GAP
    tw = max((t.shape[1] for t in tiles), default=TILE_H)
    columns = max(1, min(columns, len(tiles) or 1))
    nrows = max(1, -(-len(tiles) // columns))
    width = max(columns * (tw + gap) + gap, 560)
    sheet = np.full((HEADER_H + nrows * (TILE_H + gap) + gap, width, 3), 255, np.uint8)
    for k, tile in enumerate(tiles):
        r, c = divmod(k, columns)
        y, x = HEADER_H + gap + r * (TILE_H + gap), gap + c * (tw + gap)
        sheet[y:y + TILE_H, x:x + tile.shape[1]] = tile
    text = f"{name}: {len(tiles)} of {n_frames} frames, evenly sampled"
    cv2.putText(sheet, text, (gap + 2, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (30, 30, 30), 1, cv2.LINE_AA)
    x = gap + 2
    for leg in "ab":
        cv2.line(sheet, (x, 34), (x + 22, 34), bgr(LEG_COLOURS[leg]), 3, cv2.LINE_AA)
        cv2.putText(sheet, f"leg {leg}", (x + 27, 38), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (30, 30, 30), 1,
                    cv2.LINE_AA)
        x += 85
    if note:
        cv2.putText(sheet, "note: " + note, (gap + 2, 56), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 170), 1,
                    cv2.LINE_AA)
    return sheet


def write_contact_sheet(ga: GaitAnalysis, recording: str | Path, out: str | Path) -> str | None:
    """Write the contact sheet PNG to `out`; returns the sheet's note (None when frames were shown)."""
    sheet, note = contact_sheet(ga, recording)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), sheet):
        raise InputError(out, "could not write the contact sheet")
    return note
