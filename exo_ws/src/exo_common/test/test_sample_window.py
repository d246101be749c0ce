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


def test_a_window_taken_while_the_writer_appends_is_in_order():
    """The writer (the cycle thread) may append between a reader's look at the count and its copy:
    that copy holds the newest sample where the window's oldest was; the reader must take another."""
    w = SampleWindow(8)
    for k in range(20):
        w.append(float(k))
    real = w._a

    class WriterInTheCopy:
        appended = 0

        def __setitem__(self, i, x):
            real[i] = x

        def __getitem__(self, key):   # the reader's copy of the newest samples begins
            if not self.appended:
                self.appended = 1
                w.append(20.0)
            return real[key]

    w._a = WriterInTheCopy()
    assert w.last(8).tolist() == [float(k) for k in range(13, 21)]
    assert w.last().tolist() == [float(k) for k in range(13, 21)]
    w._a = real
    assert w.last(3).tolist() == [18.0, 19.0, 20.0]   # an append that overwrote none of them: one copy


def test_a_window_needs_a_size():
    with pytest.raises(ValueError, match="size >= 1"):
        SampleWindow(0)
