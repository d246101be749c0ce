"""The controller's reference stream: taken at enable, kept against a second publisher."""
from exo_control.reference_source import ReferenceSource


def test_a_second_stream_is_refused_after_enable_and_taken_before():
    s = ReferenceSource(max_gap=5)
    assert s.admit(1) is None and s.admit(900) is None     # disabled: anyone's
    s.lock()
    assert s.admit(4711) is None                           # the first after enable takes the lock
    assert s.admit(4712) is None and s.admit(4715) is None  # its stream, two lost
    why = s.admit(1)                                       # a model node started by mistake
    assert why and "second publisher" in why and "#4715" in why
    assert s.admit(3) is not None and s.admit(4716) is None  # the stream goes on, the other still refused
    assert s.admit(4716) is not None                       # a repeated number is not the stream's either
    assert s.admit(4722) is not None                       # beyond the gap
    assert s.refused == 4
    s.release()
    assert s.admit(2) is None                              # disabled again: anyone's
    s.lock()
    assert s.admit(2) is None and s.admit(4717) is not None  # the new enable took the other stream


def test_an_rmw_without_sequence_numbers_is_counted_not_refused():
    s = ReferenceSource()
    s.lock()
    assert s.admit(None) is None and s.unnumbered == 1
