"""Tables keyed by stamp in whole milliseconds, looked up within a tolerance: the stamps of one instant
as different publishers write them differ by float rounding, or by a tick of their clocks."""
from __future__ import annotations

from typing import TypeVar

T = TypeVar("T")


def ms(stamp: float) -> int:
    """A stamp (s) as the key of such a table."""
    return int(round(stamp * 1000))


def nearest(table: dict[int, T], stamp: float, tolerance_ms: int) -> T | None:
    """The entry whose key is nearest ``stamp``'s, at most ``tolerance_ms`` away (of two as near, the
    earlier); None if there is none."""
    k = ms(stamp)
    if k in table:
        return table[k]
    for d in range(1, tolerance_ms + 1):
        if k - d in table:
            return table[k - d]
        if k + d in table:
            return table[k + d]
    return None
