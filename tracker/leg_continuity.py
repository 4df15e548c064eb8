"""Which leg is which, from how steadily the legs move: the costs that tell a crossing's two labellings apart.

The image cannot tell the legs apart where they cross: both labellings fit it alike. What differs is the
motion: the wrong labelling makes both legs jump where it exchanged them. Each cost here is the
tracker's own prediction prior (tracking.prior_costs: weight × (distance / search radius)² per node) on
the knees and ankles, against the tracker's prediction (leg_prior) or against a constant-velocity one
from a labelling's own two previous frames (continuity), which no predictor that has learnt the jump can
excuse.
"""

from __future__ import annotations

import numpy as np

from .leg_identity import NODE_SWAP

LEG_NODES = [7, 8, 9, 10]  # knees and ankles; legs a and b share their search radii


def _cost(result, nodes: np.ndarray, expected: np.ndarray) -> float:
    d2 = np.sum((nodes[LEG_NODES] - expected[LEG_NODES]) ** 2, axis=1)
    return float(np.nansum(result.prior_weight * d2 / np.maximum(result.radii[LEG_NODES], 1.0) ** 2))


def leg_prior(result, nodes: np.ndarray) -> float:
    """The prediction prior's cost of a figure's leg nodes in a frame, as the DP charged it; 0 without one."""
    if result.predicted is None or result.radii is None:
        return 0.0
    return _cost(result, nodes, result.predicted)


def steps(results: list) -> np.ndarray:
    """Per result from the third on, the cost of its legs against a constant-velocity prediction from the
    two results before it (0 where the frame had no prediction prior)."""
    out = np.zeros(max(0, len(results) - 2))
    for i, (r0, r1, r) in enumerate(zip(results, results[1:], results[2:], strict=False)):
        if r.radii is not None:
            out[i] = _cost(r, r.nodes, 2 * r1.nodes - r0.nodes)
    return out


def continuity(results: list) -> float:
    """What a labelling pays for its legs' jumps over a run of results (see steps)."""
    return float(steps(results).sum())


def fork_frame(results: list) -> tuple[int, float]:
    """(index, gain) of the frame of a crossing where exchanging the fitted legs lowers the prediction
    prior's cost most (the frame a wrong labelling jumped at), gain the cost it saves; when no exchange
    saves any, the frame where the thighs were closest (there the two labellings differ least), gain ≤ 0."""
    gains = [leg_prior(r, r.nodes) - leg_prior(r, r.nodes[NODE_SWAP]) for r in results]
    best = int(np.argmax(gains))
    if gains[best] > 0:
        return best, float(gains[best])
    m = int(np.argmin([abs(float(r.clinical[0] - r.clinical[2])) for r in results]))
    return m, float(gains[m])


def exchange_frame(results: list) -> int | None:
    """The index from which exchanging the legs of every result makes the run's legs move on most steadily,
    None when no exchange at least halves the cost of the steps it changes and saves one radius's prior
    cost (one node one search radius off its prediction): legs tracked through a crossing the wrong way
    round jump there, and exchanged they move on steadily; misfits inside a crossing are jumps either way.

    Exchanging from j changes only the steps of j and j + 1: later ones see three exchanged figures,
    and legs a and b are charged alike."""
    if len(results) < 3:
        return None
    base = steps(results)
    best, where = 0.0, None
    for j in range(2, len(results)):
        mixed = results[j - 2:j] + [_Swapped(r) for r in results[j:j + 2]]
        new = steps(mixed)  # the steps of j and (if any) j + 1
        old = base[j - 2:j]
        before, after = float(old[:new.size].sum()), float(new.sum())
        bar = results[j].prior_weight if results[j].radii is not None else np.inf
        if after <= before / 2 and before - after > max(best, bar):
            save = before - after
            best, where = save, j
    return where


class _Swapped:
    """A result's view with its legs exchanged (for costs only)."""

    def __init__(self, result) -> None:
        self.nodes = result.nodes[NODE_SWAP]
        self.radii = None if result.radii is None else result.radii[NODE_SWAP]
        self.prior_weight = result.prior_weight
