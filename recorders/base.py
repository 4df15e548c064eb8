"""The recorder interface: run metadata once, then every frame's result, then close; and a fan-out.

The tracker never imports a recorder: the CLI hands it one (or a `FanOut` of several) to log into.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from tracker.tracking import FrameResult


class Recorder:
    """A sink for one run: `begin(meta)` once, `write(result, frame)` per frame, `close()` always."""

    frames: int = 0

    def begin(self, meta: dict[str, Any]) -> None:
        """Receive the run metadata (input, frame size, fps, configuration, version, stick lengths)."""

    def write(self, result: FrameResult, frame: np.ndarray) -> None:
        """Log one frame's result and its input image."""
        raise NotImplementedError

    def close(self) -> None:
        """Flush and finish the file; safe to call more than once."""

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class FanOut(Recorder):
    """Several recorders as one: every call goes to each of them; close() closes all even if one fails."""

    def __init__(self, *recorders: Recorder) -> None:
        self.recorders = list(recorders)

    def begin(self, meta: dict[str, Any]) -> None:
        for r in self.recorders:
            r.begin(meta)

    def write(self, result: FrameResult, frame: np.ndarray) -> None:
        for r in self.recorders:
            r.write(result, frame)
        self.frames += 1

    def close(self) -> None:
        errors = []
        for r in self.recorders:
            try:
                r.close()
            except Exception as e:  # noqa: BLE001 - close the others first, then re-raise
                errors.append(e)
        if errors:
            raise errors[0]


def jsonable(value: Any) -> Any:
    """A JSON-serialisable copy of metadata values (numpy arrays, dataclasses, paths, NaN as null)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return jsonable(dataclasses.asdict(value))
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def dumps(value: Any) -> str:
    """Compact JSON of any metadata or payload value."""
    return json.dumps(jsonable(value), separators=(",", ":"), allow_nan=False)


def floats(a: np.ndarray | None) -> list[float | None] | None:
    """A float array as a JSON list (NaN → null), None stays None."""
    if a is None:
        return None
    a = np.asarray(a, dtype=float).ravel()
    values = a.tolist()
    for k in np.flatnonzero(~np.isfinite(a)).tolist():
        values[k] = None
    return values


def number(v: float) -> float | None:
    """One float for JSON (NaN / inf → null)."""
    v = float(v)
    return v if np.isfinite(v) else None
