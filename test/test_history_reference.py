"""The array-backed TrackHistory against a plain reference of its rules: per-track sample lists, np.interp
between the samples around each grid point. Random streams with gaps, jumps back and ahead, tracks that
come and go and more ids than ``max_tracks``; every refusal, every kept sample and every resampled point
must agree (exactly: both interpolate as np.interp does)."""
import numpy as np
import pytest

from causal_predict_ros.errors import FrameError
from causal_predict_ros.tracking.history import TrackHistory


class Reference:
    """The rules of tracking/history.py written the slow, obvious way (the code they replaced)."""

    def __init__(self, max_tracks, max_gap=1.0, forget_after=2.0, reset_jump=1.0, keep=4.2, confirm_jump=3):
        self.max_tracks, self.max_gap, self.forget_after = max_tracks, max_gap, forget_after
        self.reset_jump, self.keep, self.confirm_jump = reset_jump, keep, confirm_jump
        self.tracks, self.last_seen, self.newest, self.jump = {}, {}, None, []

    def update(self, stamp, ids, positions):
        if self.newest is not None:
            if self.newest - self.reset_jump <= stamp <= self.newest:
                raise FrameError("stale")
            if stamp < self.newest or stamp > self.newest + self.forget_after:
                last = self.jump[-1][0] if self.jump else None
                if last is None or not last < stamp <= last + self.max_gap:
                    self.jump = []
                self.jump.append((stamp, ids, positions))
                if len(self.jump) < self.confirm_jump:
                    raise FrameError("stray")
                frames, self.jump = self.jump, []
                self.tracks, self.last_seen, self.newest = {}, {}, None
                for frame in frames:
                    self._add(*frame)
                return
        self.jump = []
        self._add(stamp, ids, positions)

    def _add(self, stamp, ids, positions):
        for i, p in zip(ids.tolist(), positions):
            if i in self.last_seen and stamp - self.last_seen[i] > self.forget_after:
                del self.tracks[i]
            track = self.tracks.setdefault(i, [])
            track.append((stamp, p[0], p[1]))
            self.tracks[i] = [s for s in track if not s[0] < stamp - self.keep]
            self.last_seen[i] = stamp
        for i in [i for i, t in self.last_seen.items() if stamp - t > self.forget_after]:
            del self.tracks[i], self.last_seen[i]
        if len(self.tracks) > self.max_tracks:
            by_age = sorted((t, i) for i, t in self.last_seen.items() if i not in set(ids.tolist()))
            for _, i in by_age[:len(self.tracks) - self.max_tracks]:
                del self.tracks[i], self.last_seen[i]
        self.newest = stamp

    def resample(self, ids, end, steps):
        out = np.full((len(ids), steps, 2), np.nan)
        grid = end - 0.4 * np.arange(steps - 1, -1, -1)
        for row, i in enumerate(ids):
            if i not in self.tracks:
                continue
            s = np.array(self.tracks[i])
            t = s[:, 0]
            k = np.minimum(np.maximum(np.searchsorted(t, grid), 1), max(len(t) - 1, 1))
            inside = (grid >= t[0] - 1e-6) & (grid <= t[-1] + 1e-6)
            if len(t) > 1:
                inside &= (t[k] - t[k - 1]) <= self.max_gap + 1e-9
            out[row, :, 0], out[row, :, 1] = np.interp(grid, t, s[:, 1]), np.interp(grid, t, s[:, 2])
            out[row, ~inside] = np.nan
        return out


@pytest.mark.parametrize("seed", range(40))
def test_the_array_history_keeps_the_rules_of_the_reference(seed):
    rng = np.random.default_rng(seed)
    fast_rate = seed % 4 == 0                         # 100-500 Hz: rows outgrow their first allocation
    max_tracks = int(rng.integers(5, 40))
    ref, got = Reference(max_tracks), TrackHistory(max_tracks=max_tracks)
    pool = np.arange(150 if fast_rate else 60) - 20            # negative ids too (markers can have them)
    t = 100.0
    for _ in range(400 if fast_rate else 150):
        step = rng.uniform(0.002, 0.01) if fast_rate else rng.uniform(0.02, 0.2)
        if rng.random() < 0.25:
            step = rng.choice([0.33, 0.7, 1.5, 2.5, -0.5, -5.0])          # gaps, forgetting, jumps
        t += step
        ids = rng.choice(pool, int(rng.integers(0, 70 if fast_rate else 25)), replace=False)
        positions = rng.normal(size=(len(ids), 2)) * 5
        refused = []
        for h in (ref, got):
            try:
                h.update(t, ids, positions)
                refused.append(False)
            except FrameError:
                refused.append(True)
        assert refused[0] == refused[1]
        if refused[0] and ref.newest is not None:
            t = ref.newest
        assert got.ids().tolist() == sorted(ref.tracks) and len(got) == len(ref.tracks)
        for i in ref.tracks:
            np.testing.assert_array_equal(got.samples(i), np.array(ref.tracks[i]))
        if ref.newest is None:
            continue
        query = np.r_[pool[:40], 999]                  # 999: never a track
        for end, steps in ((ref.newest, 8), (ref.newest - rng.uniform(0, 3), 1), (ref.newest - 1.0, 20)):
            np.testing.assert_array_equal(got.resample(query, end, steps), ref.resample(query, end, steps))


def test_memory_follows_the_crowd_and_the_rate_down():
    """A thousand tracks seen once and one track stamped every millisecond: while they live the arrays
    are bounded by rows x max_samples; once they are forgotten, by what is left."""
    h = TrackHistory(max_tracks=1000)
    t = 0.0
    for k in range(11):
        h.update(t, np.arange(100) + 100 * k, np.zeros((100, 2)))
        t += 0.1
    for _ in range(6000):                                   # 6 s at 1 kHz
        h.update(t, [5], [[0.0, 0.0]])
        t += 0.001
    kept = h.samples(5)
    assert len(h) == 1 and h.max_samples // 2 <= len(kept) <= h.max_samples and kept[-1, 0] == pytest.approx(t - 0.001)
    assert h._t.shape[1] <= h.max_samples and h._t.size <= 64 * h.max_samples     # (rows, samples) shrank back


def test_frames_in_read_only_or_reused_buffers():
    """Inputs a caller cannot write (a broadcast, a buffer) are taken, and a buffer reused after the call
    does not change what the history holds."""
    h = TrackHistory()
    ids = np.frombuffer(np.array([1, 2], np.int64).tobytes(), np.int64)
    h.update(0.0, ids, np.broadcast_to([[1.0, 2.0]], (2, 2)))
    mine = np.array([1, 2])
    h.update(0.1, mine, np.array([[1.0, 2.0], [3.0, 4.0]]))
    mine[:] = [7, 8]
    assert h.window()[0].tolist() == [1, 2] and h.resample(ids, 0.1, 1).shape == (2, 1, 2)


@pytest.mark.parametrize("positions, bound, message", [
    ([[2e4, 0.0], [np.nan, 0.0]], 1e4, "non-finite"),       # non-finite is named first, wherever it is
    ([[np.inf, 0.0]], np.inf, "non-finite"),                # even without a bound
    ([[2e4, 0.0], [0.0, 0.0]], 1e4, "beyond the bound"),
])
def test_the_frame_check_names_the_first_kind_of_fault(positions, bound, message):
    with pytest.raises(FrameError, match=message):
        TrackHistory(max_coordinate=bound).update(0.0, np.arange(len(positions)), positions)
