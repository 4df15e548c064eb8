"""The module caches' LRU: what it keeps, what it drops, and what it counts."""

from __future__ import annotations

import numpy as np

from tracker.bounded_cache import BoundedCache


def test_entries_beyond_the_budget_go_least_recent_first():
    cache = BoundedCache(2)
    cache.put("a", 1)
    cache.put("b", 2)
    assert cache.get("a") == 1
    cache.move_to_end("a")  # a hit, as the callers mark it: "b" is now the oldest
    cache.put("c", 3)
    assert cache.get("b") is None and cache.get("a") == 1 and cache.get("c") == 3
    assert len(cache) == cache.held == 2


def test_sizes_count_toward_the_budget_and_a_replaced_value_is_uncounted():
    cache = BoundedCache(10, lambda v: v.size)
    cache.put("a", np.zeros(4))
    cache.put("b", np.zeros(4))
    cache.put("a", np.zeros(6))  # replaces: 6 + 4 held, not 4 + 4 + 6
    assert cache.held == 10 and len(cache) == 2
    cache.put("c", np.zeros(3))  # 13 > 10: "b" (least recent) goes, then 9 ≤ 10
    assert cache.get("b") is None and cache.held == 9
    assert sorted(v.size for v in cache.values()) == [3, 6]
    cache.clear()
    assert len(cache) == cache.held == 0 and not cache
