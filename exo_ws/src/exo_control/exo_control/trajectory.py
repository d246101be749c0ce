"""References as trajectory chunks: a JointTrajectory sampled at the control rate (rclpy-free).

The model node publishes /exo/reference at <= 50 Hz as a chunk of points covering a horizon of at
least two publish periods; the controller samples the newest chunk every control cycle, as
ros2_control's joint_trajectory_controller does:

- ``chunk_from_msg`` checks a trajectory_msgs/JointTrajectory (taken duck-typed: any object with
  ``header.stamp.sec/nanosec``, ``joint_names`` and ``points[i].positions/velocities/
  accelerations/effort/time_from_start.sec/nanosec``) and converts it into an immutable ``Chunk``.
  Joints are mapped by name (any order, as joint_trajectory_controller); the set must equal the
  controller's ``joints`` exactly (no missing, extra or repeated names).
- ``Chunk.sample(when)`` gives position rad, velocity rad/s, acceleration rad/s^2 and effort N m
  at an absolute time ``when`` (s since the epoch, the clock of header.stamp):
  before the first point the first point's values; between two points a quintic Hermite
  polynomial from position, velocity and acceleration at both ends when the chunk has all three,
  cubic Hermite when it has positions and velocities, linear when it has positions only (the
  spline of joint_trajectory_controller); effort linear. Velocity and acceleration are the
  derivatives of that polynomial (not interpolated separately). After ``Chunk.end`` it returns
  None: the caller FAULTs 'reference stream stale'.

Polynomial coefficients are computed once per chunk (at <= 50 Hz); a sample is a bisection on the
time list, a few writes into a preallocated (4, 8) basis matrix and one (4, 8) @ (8, J) product
(benchmarks/trajectory_sample.py).
"""
from __future__ import annotations

import math
import threading
from bisect import bisect_right
from dataclasses import dataclass, field

import numpy as np

# basis matrix rows: position, velocity, acceleration (columns 0..5: coefficients of tau^0..tau^5
# and their derivatives) and effort (columns 6, 7: e0 + tau * slope)
_DERIV = np.array([[1, 1, 1, 1, 1, 1], [0, 1, 2, 3, 4, 5], [0, 0, 2, 6, 12, 20]], dtype=float)


#: the largest magnitude a reference may carry, per field (rad, rad/s, rad/s^2, N m): far beyond
#: any gait (knee speeds ~7 rad/s, accelerations ~200 rad/s^2, joint torques ~100 N m) and far
#: below what overflows the Hermite coefficients (found by the reference fuzzing: a position of
#: 1.8e306 rad made a NaN torque command)
PLAUSIBLE = {"position": 2 * math.pi, "velocity": 100.0, "acceleration": 1e4, "effort": 1e4}


class NonFiniteReference(ValueError):
    """A trajectory with NaN or inf: a fault of its source (the controller faults on it), not only
    a malformed message to ignore."""


def _hermite(h, p0, v0, a0, p1, v1, a1) -> np.ndarray:
    """(6, m, J) coefficients c_k of the m segments' p(tau) = sum c_k tau^k, tau in s from a
    segment's start, h (m, 1) their durations, p0 ... a1 (m, J) the values at their two ends:
    quintic through (p, v, a) at both ends; cubic when a is None; linear when v is None."""
    c = np.zeros((6,) + p0.shape)
    d = p1 - p0
    c[0] = p0
    if v0 is None:
        c[1] = d / h
    elif a0 is None:
        c[1] = v0
        c[2] = (3 * d - (2 * v0 + v1) * h) / h**2
        c[3] = (-2 * d + (v0 + v1) * h) / h**3
    else:
        c[1], c[2] = v0, a0 / 2
        c[3] = (20 * d - (8 * v1 + 12 * v0) * h - (3 * a0 - a1) * h * h) / (2 * h**3)
        c[4] = (-30 * d + (14 * v1 + 16 * v0) * h + (3 * a0 - 2 * a1) * h * h) / (2 * h**4)
        c[5] = (12 * d - 6 * (v1 + v0) * h + (a1 - a0) * h * h) / (2 * h**5)
    return c


@dataclass(frozen=True, eq=False)
class Chunk:
    """A reference trajectory chunk in the controller's joint order.

    joints        joint names (tuple), the column order of every array
    start         s since the epoch: the absolute time of time_from_start = 0 (header.stamp)
    t             (n,) time_from_start of the points, s, strictly increasing
    position      (n, J) rad (hip flexion +, knee flexion -)
    velocity      (n, J) rad/s, or None (not given: linear interpolation)
    acceleration  (n, J) rad/s^2, or None (not given: cubic, or linear without velocity)
    effort        (n, J) N m feed-forward joint torque (+ in the + angle sense); zeros if not given
    hold_s        s a single-point chunk holds after its point (ignored with several points)
    """
    joints: tuple
    start: float
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray | None = None
    acceleration: np.ndarray | None = None
    effort: np.ndarray | None = None
    hold_s: float = 0.0
    _coef: np.ndarray = field(init=False, repr=False)     # (n-1, 8, J) per segment
    _first: np.ndarray = field(init=False, repr=False)    # (4, J) the first point's values
    _tl: list = field(init=False, repr=False)             # t as floats, for bisect
    _end: float = field(init=False, repr=False)

    def __post_init__(self):
        set_ = object.__setattr__
        t = np.array(self.t, dtype=float).reshape(-1)
        n, nj = t.size, len(self.joints)
        if n == 0:
            raise ValueError("trajectory has no points")

        def arr(name, required):
            a = getattr(self, name)
            if a is None:
                if required:
                    raise ValueError(f"trajectory has no {name}")
                return None
            a = np.array(a, dtype=float)
            if a.shape != (n, nj):
                raise ValueError(f"{name} has shape {a.shape}, expected ({n}, {nj})")
            if not np.all(np.isfinite(a)):
                raise NonFiniteReference(f"non-finite {name} in the trajectory")
            over = np.abs(a) > PLAUSIBLE[name]
            if over.any():
                i, j = (int(k[0]) for k in np.nonzero(over))
                raise ValueError(f"point {i}: {name} of {self.joints[j]} {a[i, j]:.6g} beyond the plausible "
                                 f"+-{PLAUSIBLE[name]:g} (trajectory.PLAUSIBLE)")
            a.setflags(write=False)
            return a

        pos, vel, acc = arr("position", True), arr("velocity", False), arr("acceleration", False)
        eff = arr("effort", False)
        if acc is not None and vel is None:
            raise ValueError("trajectory has accelerations but no velocities")
        if eff is None:
            eff = np.zeros((n, nj))
            eff.setflags(write=False)
        if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
            raise ValueError(f"time_from_start not strictly increasing: {t.tolist()}")
        if not (math.isfinite(self.start) and math.isfinite(self.hold_s) and self.hold_s >= 0):
            raise ValueError(f"start {self.start} s / hold_s {self.hold_s} s must be finite, hold_s >= 0")
        t.setflags(write=False)
        set_(self, "joints", tuple(self.joints))
        for name, a in (("t", t), ("position", pos), ("velocity", vel), ("acceleration", acc), ("effort", eff)):
            set_(self, name, a)
        coef = np.zeros((n - 1, 8, nj))
        if n > 1:
            h = np.diff(t)[:, None]
            lo, hi = (lambda a: None if a is None else a[:-1]), (lambda a: None if a is None else a[1:])
            coef[:, :6] = _hermite(h, pos[:-1], lo(vel), lo(acc), pos[1:], hi(vel), hi(acc)).transpose(1, 0, 2)
            coef[:, 6], coef[:, 7] = eff[:-1], np.diff(eff, axis=0) / h
        coef.setflags(write=False)
        zero = np.zeros(nj)
        first = np.array([pos[0], zero if vel is None else vel[0], zero if acc is None else acc[0], eff[0]])
        first.setflags(write=False)
        set_(self, "_coef", coef)
        set_(self, "_first", first)
        set_(self, "_tl", t.tolist())
        set_(self, "_end", float(self.start + t[-1] + (self.hold_s if n == 1 else 0.0)))

    @property
    def end(self) -> float:
        """s since the epoch after which the chunk is stale: the last point's time; for a single
        point its time + hold_s."""
        return self._end

    def buffer(self) -> np.ndarray:
        """An ``out`` buffer for ``sample``: (4, J) rows position, velocity, acceleration, effort."""
        return np.zeros((4, len(self.joints)))

    def sample(self, when: float, out: np.ndarray | None = None):
        """(position rad, velocity rad/s, acceleration rad/s^2, effort N m), each (J,), at ``when``
        (s since the epoch), written into ``out`` ((4, J) float64 C-contiguous, e.g. ``buffer()``)
        and returned as its rows; None when ``when`` is after ``end`` (or NaN): stale."""
        if not when <= self._end:
            return None
        if out is None:
            out = np.empty((4, len(self.joints)))
        rel = when - self.start
        tl = self._tl
        if rel <= tl[0] or len(tl) == 1:
            np.copyto(out, self._first)
        else:
            i = min(bisect_right(tl, rel), len(tl) - 1) - 1
            tau = rel - tl[i]
            np.dot(_basis()(tau), self._coef[i], out=out)
        return out[0], out[1], out[2], out[3]


class _Basis:
    """The (4, 8) basis matrix M(tau) with [pos; vel; acc; eff] = M(tau) @ coef, preallocated and
    refilled in place; one per thread (``_basis()``), so concurrent samplers cannot share it."""

    def __init__(self):
        self.m = np.zeros((4, 8))
        self.pw = np.zeros(8)              # [0, 0, 1, tau, ..., tau^5]
        self.pw[2] = 1.0
        # rows pw[2:8], pw[1:7], pw[0:6]: tau^k, tau^(k-1), tau^(k-2) under column k
        self.shifted = np.lib.stride_tricks.as_strided(self.pw[2:], shape=(3, 6),
                                                       strides=(-self.pw.itemsize, self.pw.itemsize))
        self.top = self.m[:3, :6]
        self.m[3, 6] = 1.0

    def __call__(self, tau: float) -> np.ndarray:
        t2 = tau * tau
        t3 = t2 * tau
        self.pw[3:] = (tau, t2, t3, t3 * tau, t3 * t2)
        np.multiply(self.shifted, _DERIV, out=self.top)
        self.m[3, 7] = tau
        return self.m


_local = threading.local()


def _basis() -> _Basis:
    b = getattr(_local, "basis", None)
    if b is None:
        b = _local.basis = _Basis()
    return b


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def chunk_from_msg(msg, joints, hold_s: float, now: float) -> Chunk:
    """A ``Chunk`` in the order of ``joints`` from a JointTrajectory ``msg`` (duck-typed, see the
    module docstring); ``hold_s`` s a single point is held (the controller's reference_timeout_s);
    ``now`` s since the epoch replaces a header stamp of 0 (as joint_trajectory_controller).
    Raises ValueError with a one-line reason for: joint names that are not ``joints`` in some order,
    no points, positions of the wrong length, velocities/accelerations/effort present with the
    wrong length or on some points only, accelerations without velocities, non-finite values,
    time_from_start not strictly increasing."""
    joints = tuple(joints)
    names = list(msg.joint_names)
    if len(names) != len(set(names)) or set(names) != set(joints):
        raise ValueError(f"reference joints {names} are not {list(joints)}")
    cols = [names.index(j) for j in joints]
    pts = list(msg.points)
    if not pts:
        raise ValueError("trajectory has no points")
    nj = len(joints)

    def field_(name, required):
        """(n, J) array of one point field in the order of ``joints``; None if no point has it."""
        rows = [list(getattr(p, name)) for p in pts]
        if not required and not any(rows):
            return None
        for i, r in enumerate(rows):
            if len(r) != nj:
                raise ValueError(f"point {i}: {len(r)} {name} for {nj} joints"
                                 + ("" if required else f" (give {name} on every point or on none)"))
        a = np.array(rows, dtype=float)[:, cols]
        finite = np.all(np.isfinite(a), axis=1)
        if not finite.all():
            raise NonFiniteReference(f"point {int(np.argmin(finite))}: non-finite {name}")
        return a

    pos = field_("positions", True)
    vel, acc, eff = field_("velocities", False), field_("accelerations", False), field_("effort", False)
    t = np.array([_seconds(p.time_from_start) for p in pts])
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ValueError(f"time_from_start not strictly increasing: point {i} at {t[i]:.9f} s "
                         f"after {t[i - 1]:.9f} s")
    stamp = msg.header.stamp
    start = now if (stamp.sec == 0 and stamp.nanosec == 0) else _seconds(stamp)
    return Chunk(joints, start, t, pos, vel, acc, eff, float(hold_s))
