"""The cost of a stick whose length leaves the person's held length: the held lengths place the joints
the image cannot place.

Along a straight limb the skeleton does not tell where a joint lies: the hip sits above the skeleton's
fork at the crotch, a straight knee anywhere on the leg's line. With the length tolerance as the only
bound the fit slid the hip down to the fork (clean rendered scenes: thighs ~5 % short, trunk ~4 % long,
hips 2–3 px low, knee flexion +1.6° when straight and −2.5° when bent). A stick δ px longer or shorter
than held costs δ × a potential per px: the held length decides where the image has no say, and the
image still overrules it where the longer or shorter stick explains it better than that.

The shanks are not held (HELD_STICKS): once the thigh is, its length from the hip places a straight knee,
and the ankle ends a stick where the image ends it (where the shank's skeleton meets the foot's, ~3 px
above the joint on rendered scenes). Held as well, the shank's length pulled the swing leg's knee along
its shank where the legs cross: held at the measured lengths (person_lengths, shanks 7–9 % short) it slid
below the true knee, off the thigh, and the legs swapped for the rest of the run (seed 5 all nuisances,
16 frames); tools/accuracy.py seeds 0–9 at Winter's lengths: 97/110 rows, 4 swaps with the shanks held,
104 and 1 without.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import numpy as np

from .dp import SearchArea
from .figure import N_NODES, PARENT
from .stick_energy import pair_lengths

StickCost = Callable[[np.ndarray], np.ndarray]
SHANKS = (9, 10)  # far nodes (the ankles) of the sticks left free
HELD_STICKS = tuple(k for k in range(1, N_NODES) if k not in SHANKS)  # the sticks charged, by far node


def length_cost_table(parent: SearchArea, child: SearchArea, held: float, per_px: float) -> np.ndarray:
    """(|A(parent)|, |A(child)|) cost per_px × |stick length − held| of every pair of candidates."""
    return per_px * np.abs(pair_lengths(parent.points(), child.points()) - float(held))


def with_length_costs(areas: Sequence[SearchArea], held: np.ndarray, per_px: float, sticks: Iterable[int],
                      costs: dict[int, StickCost] | None = None) -> dict[int, StickCost] | None:
    """dp.solve stick_costs: the given ones (orientation costs, by far node k) plus the length cost of
    every stick in `sticks` on these areas. None when there is nothing to add (per_px ≤ 0, no costs)."""
    out = dict(costs or {})
    if per_px > 0:
        for k in sticks:
            table = length_cost_table(areas[PARENT[k]], areas[k], held[k - 1], per_px)
            other = out.get(k)
            out[k] = (lambda theta, t=table: t) if other is None else \
                (lambda theta, t=table, f=other: t + f(theta))
    return out or None
