"""How the solver's parallel loops share out work that is uneven along the loop.

The rows of a grid near the goal or next to obstacles cost far more than the others (a node
within the seeding horizon tries every sampled pose of the goal set; a node beside a wall checks
its steps exactly), and they lie together. Split into one contiguous range per thread, as a
parallel loop is by default, one thread gets most of them. Taken in ``BLOCKS`` interleaved
blocks (block ``b`` holds the items ``b, b + BLOCKS, b + 2 BLOCKS, ...``), every thread gets a
share of each part. Each item is worked out alone, so the results are the same, to the bit, in
any order and on any number of threads.
"""

from __future__ import annotations

from numba import njit

# Interleaved blocks per loop: several per thread on any machine this runs on (a fixed number,
# not the thread count, so that the compiled loops can be cached).
BLOCKS = 64


@njit(cache=True, inline="always")
def interleaved_blocks(total):
    """The number of interleaved blocks for ``total`` items: ``for b in prange(n)`` over ``for
    item in range(b, total, n)`` visits each item once."""
    return max(1, min(total, BLOCKS))
