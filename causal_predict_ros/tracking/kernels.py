"""The compiled inner loops of :class:`~.history.TrackHistory`: finding a frame's tracks, appending its
samples and reading tracks on a grid. The rules live in history.py; these only walk its arrays (a row
per track, samples oldest first), because the same work as numpy calls costs more than the bag read
it follows (about 10x for the resampling). Signatures are explicit, so they compile, or load from
numba's cache, when imported, never on a node's first frame.
"""
from __future__ import annotations

import numpy as np
from numba import njit

IDS, SAMPLES, XY, F8 = "int64[:]", "float64[:, :]", "float64[:, :, :]", "float64"
NEW_IDS, NO_ROOM, STALE, APPENDED = 0, 1, 2, 3        # what append did
VALID, NOT_FINITE, TOO_FAR, DUPLICATE = 0, 1, 2, 3   # what check found


@njit(f"int64({IDS}, float64[:, :], {F8})", cache=True, nogil=True)
def check(ids, positions, bound):
    """Whether a frame's positions are finite and within ``bound`` of the origin in x and y, and its ids
    distinct: NOT_FINITE before TOO_FAR before DUPLICATE, else VALID."""
    too_far = False
    for k in range(positions.shape[0]):
        for d in range(2):
            v = abs(positions[k, d])
            if not v < np.inf:                              # NaN or inf
                return NOT_FINITE
            too_far |= v > bound
    if too_far:
        return TOO_FAR
    ordered = np.sort(ids)
    for k in range(1, len(ordered)):
        if ordered[k] == ordered[k - 1]:
            return DUPLICATE
    return VALID


@njit(f"void({IDS}, {IDS}, {IDS}, {IDS})", cache=True, nogil=True)
def lookup(index_ids, index_rows, ids, rows):
    """``rows[k]``: the row of track ``ids[k]`` (-1 for none), by binary search of the ascending
    ``index_ids``."""
    for k in range(len(ids)):
        lo, hi = 0, len(index_ids)
        while lo < hi:
            mid = (lo + hi) // 2
            if index_ids[mid] < ids[k]:
                lo = mid + 1
            else:
                hi = mid
        rows[k] = index_rows[lo] if lo < len(index_ids) and index_ids[lo] == ids[k] else -1


@njit(f"int64({SAMPLES}, {XY}, {IDS}, float64[:], {IDS}, {IDS}, {IDS}, {F8}, float64[:, :], {IDS}, {F8})",
      cache=True, nogil=True)
def append(t, xy, count, last, index_ids, index_rows, ids, stamp, positions, rows, forget_after):
    """One sample at ``stamp`` for each track of ``ids`` (positions (n, 2) in the same order), their rows
    left in ``rows``. Writes nothing and says why when a track is unseen for longer than ``forget_after``
    (STALE), an id has no row yet (NEW_IDS) or a row is full (NO_ROOM); APPENDED otherwise."""
    for r in range(len(last)):
        if stamp - last[r] > forget_after:                  # (a free row's last is inf)
            return STALE
    lookup(index_ids, index_rows, ids, rows)
    for k in range(len(rows)):
        if rows[k] < 0:
            return NEW_IDS
        if count[rows[k]] >= t.shape[1]:
            return NO_ROOM
    for k in range(len(rows)):
        r = rows[k]
        c = count[r]
        t[r, c] = stamp
        xy[r, c, 0] = positions[k, 0]
        xy[r, c, 1] = positions[k, 1]
        count[r] = c + 1
        last[r] = stamp
    return APPENDED


@njit(f"void({SAMPLES}, {XY}, {IDS}, float64[:], {IDS}, float64[:], {F8}, {F8}, {XY})", cache=True, nogil=True)
def resample(t, xy, count, last, rows, grid, keep, max_gap, out):
    """``out[k, s]``: track ``rows[k]`` at ``grid[s]``, as ``np.interp`` computes it between the two kept
    samples around that point; left as it is (NaN) for row -1, for a point more than 1 µs outside the
    kept samples, and for one inside a gap longer than ``max_gap``."""
    for k in range(len(rows)):
        r = rows[k]
        if r < 0:
            continue
        lo, hi = 0, count[r] - 1
        while lo < hi and t[r, lo] < last[r] - keep:        # samples older than keep are dropped lazily
            lo += 1
        t_first, t_last = t[r, lo], t[r, hi]
        for s in range(len(grid)):
            if grid[s] < t_first - 1e-6 or grid[s] > t_last + 1e-6:
                continue
            g = min(max(grid[s], t_first), t_last)
            if lo == hi:
                out[k, s, 0], out[k, s, 1] = xy[r, hi, 0], xy[r, hi, 1]
                continue
            a = lo + 1                                      # the first sample at or after g
            while a < hi and t[r, a] < g:
                a += 1
            t0, t1 = t[r, a - 1], t[r, a]
            if t1 - t0 > max_gap + 1e-9:
                continue
            for d in range(2):
                if g == t1:
                    out[k, s, d] = xy[r, a, d]
                else:
                    slope = (xy[r, a, d] - xy[r, a - 1, d]) / (t1 - t0)
                    out[k, s, d] = slope * (g - t0) + xy[r, a - 1, d]
