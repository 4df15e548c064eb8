"""A least-recently-used cache bounded by what it holds: the DP's and the stick energies' module caches.

Each value counts `size(value)` toward the budget (1 each: a bound on entries; an array's size: a bound
on memory). An insertion (`put`) beyond the budget drops the least recent entries. It is an OrderedDict,
so a lookup stays two C calls on the hot path — `get(key)`, then `move_to_end(key)` on a hit — where a
method of its own cost the tracker 2 % (tools/bench_tracking.py). The caches only ever hold what a
recomputation would give, so their bounds change no result.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any


def one(_: Any) -> int:
    """Size of any value in a cache bounded by its number of entries."""
    return 1


class BoundedCache(OrderedDict):
    """LRU mapping with a budget on the summed `size` of its values; insert with `put` only."""

    def __init__(self, budget: int, size: Callable[[Any], int] = one) -> None:
        super().__init__()
        self.budget = budget
        self.size = size
        self.held = 0  # summed size of the values held

    def put(self, key: Hashable, value: Any) -> None:
        """Hold value under key as the most recent, then drop the least recent beyond the budget."""
        old = self.pop(key, None)
        if old is not None:
            self.held -= self.size(old)
        self[key] = value
        self.held += self.size(value)
        while self.held > self.budget:
            self.held -= self.size(self.popitem(last=False)[1])

    def clear(self) -> None:
        super().clear()
        self.held = 0
