"""The model node's reference as trajectory chunks: a WalkReference run ahead of wall time (rclpy-free).

``ReferenceStream.chunk(now)`` returns the points from the last point-grid time at or before ``now``
to the first one at or after ``now + horizon_s``, every ``point_period_s`` -- each with its
absolute time (s since the epoch, the clock of ``now``) -- and the walk's sample at ``now`` (for the
gait state). The walk is integrated in its own fixed step ``step_s`` (the model node's file: 0.01 s,
one per point), mapped to wall time by ``origin_s``: walk step m is at ``origin_s + m * step_s`` and
point k at ``origin_s + k * point_period_s`` (``point_period_s`` a whole number of steps). The
first call sets ``origin_s = now - point_period_s``, so its first point (k = 1) is at ``now``.

The walk therefore runs ahead of wall time by up to ``horizon_s + point_period_s``: start, stop,
speed and assist commands given to the walk take effect at the walk's clock, i.e. up to that much
later in wall time than they are given (speed and assist changes wait for a stride boundary
anyway). Samples already computed for look-ahead times are kept and reused, so consecutive chunks
agree exactly where they overlap.

Wall-clock trouble: if ``now`` runs more than ``max_catch_up_s`` past what the walk has computed (a
stalled process), the walk is not integrated through the gap: ``origin_s`` moves on by whole point
periods so the walk resumes where it was at ``now`` (``skipped_s`` counts the wall time skipped). If
``now`` steps backwards, a chunk never starts before the previous chunk's start (and still spans
``horizon_s``). Times within ``SLACK_S`` (5 us) of a grid time count as on it (float rounding of
epoch times).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from .walk import Sample, WalkReference

MAX_PUBLISH_RATE_HZ = 50.0   # the reference is a chunk stream; the controller interpolates in between
MIN_HORIZON_PERIODS = 2.0    # a chunk outlasts one lost or late message
# times within this of a grid time count as on it: a float resolves 0.24 us at 1.7e9 s since the
# epoch, so "at or before now" means at or before now + 5 us
SLACK_S = 5e-6


def check_stream_parameters(publish_rate_hz: float, horizon_s: float, point_period_s: float,
                            step_s: float) -> None:
    """ValueError (one line) unless 0 < publish_rate_hz <= 50 Hz, horizon_s >= 2 publish periods,
    and point_period_s a positive whole multiple of step_s > 0."""
    if not 0 < publish_rate_hz <= MAX_PUBLISH_RATE_HZ:
        raise ValueError(f"publish_rate_hz must be in (0, {MAX_PUBLISH_RATE_HZ:g}] Hz (the reference is a "
                         f"trajectory chunk, the controller interpolates), got {publish_rate_hz}")
    if not horizon_s >= MIN_HORIZON_PERIODS / publish_rate_hz:
        raise ValueError(f"horizon_s {horizon_s} s must cover at least {MIN_HORIZON_PERIODS:g} publish periods "
                         f"({MIN_HORIZON_PERIODS / publish_rate_hz:g} s at {publish_rate_hz:g} Hz)")
    _steps_per_point(point_period_s, step_s)


def _steps_per_point(point_period_s: float, step_s: float) -> int:
    if not (step_s > 0 and point_period_s > 0):
        raise ValueError(f"step_s {step_s} s and point_period_s {point_period_s} s must be positive")
    r = round(point_period_s / step_s)
    if r < 1 or abs(r * step_s - point_period_s) > 1e-9 * point_period_s:
        raise ValueError(f"point_period_s {point_period_s} s must be a whole multiple of step_s {step_s} s")
    return int(r)


@dataclass(frozen=True)
class StreamChunk:
    """One chunk of the reference, joint order ``joints`` (exo_model params 'joints').

    start         s since the epoch: absolute time of the first point (time_from_start = 0)
    t             (n,) s from start: 0, point_period_s, 2 point_period_s, ...
    position      (n, J) rad; velocity rad/s; acceleration rad/s^2 (walk.Sample's conventions)
    effort        (n, J) N m feed-forward joint torque
    current       the walk's Sample at the last walk step at or before ``now`` (gait state)
    first         grid index k of the first point: point k is the same sample (walk step k x steps
                  per point) in every chunk that holds it, so a chunk's points are first .. first + n - 1
    """
    joints: tuple
    start: float
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    effort: np.ndarray
    current: Sample
    first: int


class ReferenceStream:
    """``walk`` (owned: step it only through this object) published as chunks, see the module
    docstring. Times in s; ``now`` in s since the epoch (any clock, as long as it is one clock)."""

    def __init__(self, walk: WalkReference, horizon_s: float = 0.1, point_period_s: float = 0.01,
                 step_s: float = 0.002, max_catch_up_s: float = 0.5):
        if not horizon_s > 0:
            raise ValueError(f"horizon_s must be positive, got {horizon_s}")
        self.walk = walk
        self.horizon_s, self.point_period_s, self.step_s = float(horizon_s), float(point_period_s), float(step_s)
        self.ratio = _steps_per_point(self.point_period_s, self.step_s)
        self.max_catch_up_s = float(max_catch_up_s)
        self.origin_s: float | None = None   # wall time of walk step 0
        self.skipped_s = 0.0                 # wall time skipped after stalls (not integrated)
        self._m = 0                          # the walk's last step computed
        self._steps: deque[Sample] = deque() # samples of steps _m - len + 1 .. _m
        self._k0 = 1                         # first point of the previous chunk

    def _grid(self, x_s: float, up: bool) -> int:
        """Point index at or before (up: at or after) wall time x_s, within SLACK_S."""
        if up:
            return math.ceil((x_s - SLACK_S - self.origin_s) / self.point_period_s)
        return math.floor((x_s + SLACK_S - self.origin_s) / self.point_period_s)

    def _last_point(self, now: float, k0: int) -> int:
        """The chunk's last point: at or after now + horizon_s, and never less than horizon_s after
        the chunk's first point k0 (which a clock stepping back leaves after now)."""
        return max(self._grid(now + self.horizon_s, up=True),
                   k0 + math.ceil((self.horizon_s - SLACK_S) / self.point_period_s))

    def chunk(self, now: float) -> StreamChunk:
        """The chunk for wall time ``now`` (s): see the module docstring."""
        if not math.isfinite(now):
            raise ValueError(f"now must be finite, got {now}")
        if self.origin_s is None:
            self.origin_s = now - self.point_period_s
        k0 = max(self._grid(now, up=False), self._k0)
        k1 = self._last_point(now, k0)
        if (k1 * self.ratio - self._m) * self.step_s > self.horizon_s + self.point_period_s + self.max_catch_up_s:
            # stalled: resume the walk at the first point after what it has computed, placed at k0
            resume = self._m // self.ratio + 1
            self.origin_s += (k0 - resume) * self.point_period_s
            self.skipped_s += (k0 - resume) * self.point_period_s
            k0 = resume
            k1 = self._last_point(now, k0)
        last_needed = k1 * self.ratio
        while self._m < last_needed:
            self._steps.append(self.walk.step(self.step_s))
            self._m += 1
        first = self._m - len(self._steps) + 1     # step number of self._steps[0]
        while first < k0 * self.ratio:
            self._steps.popleft()
            first += 1
        self._k0 = k0
        pts = [self._steps[k * self.ratio - first] for k in range(k0, k1 + 1)]
        m_now = min(max(math.floor((now + SLACK_S - self.origin_s) / self.step_s), first), self._m)
        return StreamChunk(tuple(self.walk.joints), self.origin_s + k0 * self.point_period_s,
                           np.arange(k1 - k0 + 1) * self.point_period_s,
                           *(np.array([getattr(s, f) for s in pts]) for f in ("position", "velocity", "acceleration",
                                                                                "effort")),
                           current=self._steps[m_now - first], first=k0)
