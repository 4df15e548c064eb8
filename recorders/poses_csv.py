"""The poses table: one CSV row per frame with status, energy, node positions, angles and clinical angles.

Positions are in the input's pixel coordinates (x right, y down), angles in degrees (tracker/figure.py
defines them). Rows are flushed as they are written, so an interrupted run keeps every frame so far.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from tracker.figure import POSE_COLUMNS
from tracker.tracking import FrameResult


def input_pixels(nodes: np.ndarray, scale: float) -> np.ndarray:
    """Working-pixel node coordinates → input pixels, as float32: the float32 working value times scale.

    The .mcap and .rrd hold float32 working pixels (their images are at the working resolution); going
    through float32 first makes every format's table the same float32 numbers."""
    return (np.asarray(nodes, dtype=np.float32).astype(np.float64) * scale).astype(np.float32)


def pose_row(result: FrameResult, scale: float = 1.0) -> list[str]:
    """The CSV fields of one frame (nodes to input pixels by `scale`), each value the float32 nearest the
    result's, in 9 digits: read back, it is that float32 exactly (as in .mcap and .rrd)."""
    values = np.concatenate([[result.energy], input_pixels(result.nodes.ravel(), scale), result.alpha,
                             result.clinical])
    text = [f"{v:.9g}" for v in values.astype(np.float32).tolist()]  # Python floats format ~1.4× faster
    return [str(result.index), f"{result.time_s:.6f}", result.status, *text]


class PosesCsv:
    """Writes `<path>` with the header POSE_COLUMNS and a row per frame; a context manager."""

    def __init__(self, path: str | Path, scale: float = 1.0) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.scale = scale
        self._file = open(self.path, "w", newline="")  # noqa: SIM115 - closed in close()
        self._csv = csv.writer(self._file)
        self._csv.writerow(POSE_COLUMNS)
        self.frames = 0

    def write(self, result: FrameResult) -> None:
        self._csv.writerow(pose_row(result, self.scale))
        self._file.flush()
        self.frames += 1

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> PosesCsv:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_poses(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of a poses CSV: 'status' as strings, every other column as float64."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    cols = {name: [r[i] for r in body] for i, name in enumerate(header)}
    return {k: (np.array(v) if k == "status" else np.array(v, dtype=float)) for k, v in cols.items()}
