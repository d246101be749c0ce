"""The bus cycle's timing window (exo_common.periodic.SampleWindow) against a deque of the same
length, the container it replaced."""
import collections

import numpy as np
import pytest
from exo_common.periodic import SampleWindow


@pytest.mark.parametrize("count", [0, 1, 7, 10, 11, 25, 1000])
def test_the_window_is_the_newest_samples_in_order(count):
    w, ref = SampleWindow(10), collections.deque(maxlen=10)
    for x in np.random.default_rng(count).normal(size=count):
        w.append(x)
        ref.append(float(x))
    assert len(w) == len(ref) and list(w) == list(ref)
    for n in (0, 1, 3, 10, 50):
        assert w.last(n).tolist() == list(ref)[len(ref) - min(n, len(ref)):]


class WriterInTheCopy:
    """Stands in for a window's array: the writer appends ``appends`` samples when the reader's copy
    begins (the reader's first look at the array)."""

    def __init__(self, window, appends):
        self.w, self.real, self.appends = window, window._a, appends

    def __setitem__(self, i, x):
        self.real[i] = x

    def __getitem__(self, key):
        while self.appends:
            self.appends -= 1
            self.w.append(float(self.w._n))
        return self.real[key]


def window(size, count):
    w = SampleWindow(size)
    for k in range(count):
        w.append(float(k))
    return w


@pytest.mark.parametrize("n, appends, newest", [
    (8, 1, range(13, 21)),   # one append overwrote the oldest of the eight: copied again
    (None, 1, range(13, 21)),
    (3, 5, range(17, 20)),   # five appends left the newest three of the look untouched: as they were then
    (3, 6, range(23, 26)),   # six overwrote the oldest of them: copied again, the newest three now
])
def test_a_window_taken_while_the_writer_appends_is_in_order(n, appends, newest):
    """The writer (the cycle thread) may append between a reader's look at the count and its copy;
    a copy that holds a sample newer than its look where one of the window's was must be taken again."""
    w = window(8, 20)
    w._a = WriterInTheCopy(w, appends)
    assert w.last(n).tolist() == [float(k) for k in newest]


def test_a_window_needs_a_size():
    with pytest.raises(ValueError, match="size >= 1"):
        SampleWindow(0)
