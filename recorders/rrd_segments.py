"""A long .rrd as segment files of one recording: `<name>.rrd`, then `<name>.part002.rrd`, `.part003.rrd`, …

Rerun's FileSink holds every chunk's footer entry in memory until its file is closed (~3.2 KB a chunk, ~0.3
KB a frame), so one file's memory grows with the run. The Rerun recorder therefore starts a new file every
few minutes of video with the same application and recording id (the viewer pools files by the two into one
recording, and blueprint and static data are in every file), and these helpers find a run's files again
for the readers, the viewer and the report: given any of them, all of them in order.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

from tracker.errors import InputError

PART = re.compile(r"^(?P<name>.+)\.part(?P<k>\d{3,})\.rrd$", re.IGNORECASE)


def segment_path(first: Path, k: int) -> Path:
    """The k-th file (1-based) of the run whose first file is `first` (`<name>.rrd`)."""
    first = Path(first)
    return first if k == 1 else first.with_name(f"{first.name[:-len('.rrd')]}.part{k:03d}.rrd")


def first_segment(path: str | Path) -> Path:
    """`<name>.rrd` for `<name>.rrd` and any `<name>.partNNN.rrd`."""
    path = Path(path)
    m = PART.match(path.name)
    return path.with_name(f"{m['name']}.rrd") if m else path


def segment_number(path: Path) -> int:
    """1 for `<name>.rrd`, k for `<name>.part<k>.rrd`."""
    m = PART.match(Path(path).name)
    return int(m["k"]) if m else 1


def later_segments(first: Path) -> list[Path]:
    """Every `<name>.partNNN.rrd` beside `first` (of this run or left by an earlier one), in order."""
    stem = first.name[:-len(".rrd")]
    found = [p for p in first.parent.glob(f"{glob_escape(stem)}.part*.rrd")
             if (m := PART.match(p.name)) and m["name"] == stem]
    return sorted(found, key=segment_number)


def glob_escape(text: str) -> str:
    return re.sub(r"([*?\[])", r"[\1]", text)


def recording_id(path: Path) -> str | None:
    """The recording id a .rrd file is of (None if it holds none that can be read: e.g. cut by a killed
    writer before its first message ended); a file cut later is read up to its last complete message."""
    from rerun.chunk import RrdReader

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "no footer": the crashed last segment, handled by the readers
            entries = RrdReader(path).recordings()
    except (RuntimeError, ValueError, OSError):
        from .rrd_reader import RecoveredRrd

        try:
            entries = RecoveredRrd(path).reader.recordings()
        except (InputError, RuntimeError, ValueError, OSError):
            return None
    return entries[0].recording_id if entries else None


def segment_paths(path: str | Path) -> list[Path]:
    """The files of the run `path` is a file of: `<name>.rrd` first, then `.part002.rrd`, … up to the first
    missing number, each of the first's recording id (a part of another run, e.g. left by a longer earlier
    run of the same name, ends the list; one whose id cannot be read, cut as it began, is kept, for the
    readers to call incomplete). InputError if `path` is a part whose run this does not reach."""
    path = Path(path)
    first = first_segment(path)
    if not first.is_file():
        raise InputError(path, f"the run's first segment {first.name} is missing")
    parts = later_segments(first)
    if not parts and path == first:
        return [first]  # one file, the usual case: nothing to compare
    run_id, out = recording_id(first), [first]
    for k, part in enumerate(parts, start=2):
        if segment_number(part) != k or recording_id(part) not in (run_id, None):
            break
        out.append(part)
    if path not in out:
        raise InputError(path, f"not a segment of the run {first.name} (a gap in the part numbers before it, "
                               "or another recording id)")
    return out
