"""What the user may set for an analysis: gap filling, low-pass filter, scale, normal band, direction."""

from __future__ import annotations

from dataclasses import dataclass

from tracker.errors import InputError

BANDS = ("VerySlow", "Slow", "Free", "Fast", "VeryFast")  # Schwartz et al. 2008 speed bands


@dataclass(frozen=True)
class AnalysisOptions:
    """Settings of `analyse`; the defaults follow common clinical practice (6 Hz, 4th order, 0.1 s gaps).
    A bad setting is the user's mistake: InputError, which the CLI prints as one line."""

    max_gap_s: float = 0.1  # non-ok stretches up to this long are interpolated; longer ones split the data
    cutoff_hz: float = 6.0  # low-pass cut-off of the zero-lag Butterworth filter
    filter_order: int = 4  # order of the Butterworth design (run forward and backward)
    subject_height_m: float | None = None  # scale: the subject's standing height in metres …
    px_per_m: float | None = None  # … or pixels per metre in the walking plane
    normal_band: str = "auto"  # a Schwartz 2008 band (BANDS) or "auto" (see analysis/normal.py)
    direction: int | None = None  # +1 / −1 to override the walking direction found in the recording

    def __post_init__(self) -> None:
        if self.normal_band != "auto" and self.normal_band not in BANDS:
            raise InputError(None, f"normal_band must be 'auto' or one of {', '.join(BANDS)}, "
                             f"not {self.normal_band!r}")
        if self.direction not in (None, 1, -1):
            raise InputError(None, f"direction must be +1, -1 or None, not {self.direction!r}")
        for name in ("subject_height_m", "px_per_m"):
            v = getattr(self, name)
            if v is not None and not v > 0:
                raise InputError(None, f"{name} must be positive, not {v!r}")
        if not self.cutoff_hz > 0 or self.filter_order < 1 or self.max_gap_s < 0:
            raise InputError(None, "cutoff_hz must be > 0, filter_order ≥ 1 and max_gap_s ≥ 0")
