"""The model node's chunk stream (exo_model.reference_stream) against a WalkReference stepped in a
plain loop: the documented time mapping (first call's first point at now, walk step m at
now0 - point_period_s + m step_s) says which plain-loop sample each point must equal."""
import math

import numpy as np
import pytest

from exo_model import params
from exo_model.reference_stream import ReferenceStream, check_stream_parameters
from exo_model.walk import WalkReference

STEP, PP, HORIZON = 0.002, 0.01, 0.1
T0 = 1.7e9 + 0.3617   # s since the epoch
FIELDS = ("position", "velocity", "acceleration", "effort")


class Plain:
    """The independent reference: a WalkReference stepped STEP at a time; sample(m) = after m steps."""

    def __init__(self):
        self.walk, self.samples = WalkReference(), []

    def sample(self, m):
        while len(self.samples) < m:
            self.samples.append(self.walk.step(STEP))
        return self.samples[m - 1]


def step_of(abs_t):
    """Walk step number of an absolute time (origin = T0 - PP)."""
    m = (abs_t - (T0 - PP)) / STEP
    assert abs(m - round(m)) < 1e-3, "point off the walk's step grid"
    return round(m)


def publish_times(n, rate=50.0, seed=0):
    """Publish instants: period 1 / rate with up to 3 ms of lateness each."""
    rng = np.random.default_rng(seed)
    return [T0 + i / rate + (0 if i == 0 else rng.uniform(0, 0.003)) for i in range(n)]


def test_points_are_the_walk_at_their_times_and_cover_the_horizon():
    stream, plain = ReferenceStream(WalkReference(), HORIZON, PP, STEP), Plain()
    stream.walk.start()
    plain.walk.start()
    prev = None
    for i, now in enumerate(publish_times(400)):       # 8 s: ramp-in and walking
        c = stream.chunk(now)
        if i == 0:
            assert c.start == T0
        times = c.start + c.t
        assert np.allclose(np.diff(c.t), PP, atol=1e-12) and c.t[0] == 0
        assert times[0] <= now + 5e-6 and now < times[0] + PP          # first point at or just before now
        assert times[-1] >= now + HORIZON - 1e-6 and times[-2] < now + HORIZON   # horizon covered, no more
        for k in range(len(c.t)):
            s = plain.sample(step_of(times[k]))
            for f in FIELDS:
                assert np.array_equal(getattr(c, f)[k], getattr(s, f)), (i, k, f)
        # the gait state's sample: the last walk step at or before now (5 us slack for the rounding of
        # epoch times), not a look-ahead one
        m_now = math.floor((now + 5e-6 - (T0 - PP)) / STEP)
        assert c.current.t == plain.sample(m_now).t
        assert np.array_equal(c.current.position, plain.sample(m_now).position)
        if prev is not None:   # consecutive chunks agree exactly where they overlap
            ptimes = prev.start + prev.t
            shared = [(j, k) for j, a in enumerate(ptimes) for k, b in enumerate(times) if abs(a - b) < 1e-6]
            assert len(shared) >= len(c.t) - 3
            for j, k in shared:
                for f in FIELDS:
                    assert np.array_equal(getattr(prev, f)[j], getattr(c, f)[k])
        prev = c
    assert c.current.walking and c.current.blend == 1.0 and np.abs(c.position).max() > 0.1
    assert c.joints == tuple(params.load()["joints"])


def test_commands_take_effect_at_the_walks_clock():
    """stop() reaches the walk at its own (look-ahead) time: the stream equals a plain walk stopped
    after as many steps as the stream's walk had made when the command came."""
    stream, plain = ReferenceStream(WalkReference(), HORIZON, PP, STEP), Plain()
    stream.walk.start()
    plain.walk.start()
    times = publish_times(600, seed=1)
    for now in times[:150]:
        stream.chunk(now)
    ahead = round(stream.walk.t / STEP)
    assert stream.walk.t > times[149] - (T0 - PP) + HORIZON - 1e-6     # the walk ran ahead
    stream.walk.stop()
    plain.sample(ahead)
    plain.walk.stop()
    for now in times[150:]:
        c = stream.chunk(now)
        for k, t in enumerate(c.start + c.t):
            assert np.array_equal(c.position[k], plain.sample(step_of(t)).position)
    assert not c.current.walking and np.abs(c.position).max() < 1e-9   # stopped, standing


def test_two_publish_periods_of_horizon_outlast_a_lost_message():
    stream = ReferenceStream(WalkReference(), 0.04, PP, STEP)
    times = publish_times(100, seed=2)
    chunks = [stream.chunk(now) for now in times]
    for c, later in zip(chunks, times[2:]):    # chunk i still covers the time chunk i + 2 is due
        assert c.start + c.t[-1] >= later - 0.003 - 1e-6


def test_a_stall_resumes_the_walk_without_integrating_the_gap():
    stream, plain = ReferenceStream(WalkReference(), HORIZON, PP, STEP), Plain()
    stream.walk.start()
    plain.walk.start()
    for now in publish_times(50):
        c = stream.chunk(now)
    last_t, steps = c.start + c.t[-1], round(stream.walk.t / STEP)
    now = last_t + 5.0                         # 5 s frozen
    c = stream.chunk(now)
    times = c.start + c.t
    assert times[0] <= now + 5e-6 < times[0] + PP and times[-1] >= now + HORIZON - 1e-6
    assert stream.skipped_s == pytest.approx(5.0, abs=HORIZON + 2 * PP)
    assert round(stream.walk.t / STEP) - steps <= (HORIZON + 2 * PP) / STEP   # no 5 s of integration
    # the walk resumes at the first point after what it had computed: plain-loop steps continue
    first = steps // (PP / STEP) * (PP / STEP) + PP / STEP
    for k in range(len(c.t)):
        assert np.array_equal(c.position[k], plain.sample(int(first + k * PP / STEP)).position)
    # a clock stepping back: the chunk does not start before the previous one, and covers horizon_s
    c2 = stream.chunk(now - 1.0)
    assert c2.start == c.start and c2.t[-1] >= HORIZON - 1e-9



def test_a_points_index_names_one_sample_in_every_chunk():
    """StreamChunk.first: point first + i of any chunk is the same sample wherever that index
    recurs -- walking, after a stall's resume and with the clock stepping back -- and a chunk
    never starts at a lower index than the one before (the model node builds each point's message
    once on this)."""
    stream = ReferenceStream(WalkReference(), HORIZON, PP, STEP)
    stream.walk.start()
    times = publish_times(200, seed=3)
    times += [times[-1] + 5.0 + i / 50.0 for i in range(20)]   # a 5 s stall, then on
    times += [times[-1] - 1.0 + i / 50.0 for i in range(20)]   # the clock stepped back 1 s
    seen, prev_first = {}, -1
    for now in times:
        c = stream.chunk(now)
        assert c.first >= prev_first
        prev_first = c.first
        for i in range(len(c.t)):
            fields = tuple(getattr(c, f)[i].tobytes() for f in FIELDS)
            when, was = c.start + c.t[i], seen.setdefault(c.first + i, (fields, c.start + c.t[i]))
            assert was[0] == fields and abs(was[1] - when) < 1e-6, (now, c.first + i)
    assert len(seen) > 200

@pytest.mark.parametrize("args, match", [
    ((51.0, 0.1, 0.01, 0.002), r"publish_rate_hz must be in \(0, 50\]"),
    ((0.0, 0.1, 0.01, 0.002), "publish_rate_hz"),
    ((50.0, 0.039, 0.01, 0.002), "at least 2 publish periods"),
    ((20.0, 0.099, 0.01, 0.002), r"0.1 s at 20 Hz"),
    ((50.0, 0.1, 0.005, 0.002), "whole multiple"),
    ((50.0, 0.1, 0.01, 0.0), "positive")])
def test_parameters_are_refused_with_a_reason(args, match):
    with pytest.raises(ValueError, match=match):
        check_stream_parameters(*args)


def test_defaults_are_accepted():
    check_stream_parameters(50.0, 0.1, 0.01, 0.002)
    check_stream_parameters(50.0, 0.04, 0.01, 0.002)
    with pytest.raises(ValueError, match="whole multiple"):
        ReferenceStream(WalkReference(), 0.1, 0.003, 0.002)
