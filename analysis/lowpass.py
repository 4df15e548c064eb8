"""Zero-lag low-pass: a Butterworth design run forward and backward (scipy.signal.sosfiltfilt) over
every contiguous finite stretch of a signal.

Run twice, the filter has no phase lag and its magnitude response is the square of the design's:
|H(f)|² = 1 / (1 + (tan(πf/fs) / tan(πfc/fs))^(2N)) for order N (bilinear transform, pre-warped at
the cut-off fc), i.e. −6 dB at fc. Stretches shorter than the default pad length are padded by as
much as they allow (padlen = length − 1); one or two samples are left as they are.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfiltfilt

from .gaps import runs


def design(fps: float, cutoff_hz: float, order: int) -> np.ndarray | None:
    """Second-order sections of the low-pass, or None when the cut-off is not below Nyquist."""
    if not np.isfinite(fps) or cutoff_hz >= fps / 2:
        return None
    return butter(order, cutoff_hz, btype="low", fs=fps, output="sos")


def default_padlen(sos: np.ndarray) -> int:
    """scipy's own default pad length for these sections."""
    return 3 * (2 * len(sos) + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum())))


def filtfilt_segments(x: np.ndarray, sos: np.ndarray | None) -> np.ndarray:
    """x (n, …) low-passed along axis 0, each column on its own, per contiguous finite stretch."""
    x = np.asarray(x, dtype=float)
    out = x.copy()
    if sos is None:
        return out
    flat = out.reshape(len(x), -1)
    pad = default_padlen(sos)
    for k in range(flat.shape[1]):
        for a, b in runs(np.isfinite(flat[:, k])):
            if b - a >= 3:
                flat[a:b, k] = sosfiltfilt(sos, flat[a:b, k], padlen=min(pad, b - a - 1))
    return flat.reshape(x.shape)
