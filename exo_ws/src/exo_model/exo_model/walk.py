"""The model node's reference: standing and walking with smooth transitions (rclpy-free).

``WalkReference.step(dt)`` advances time and returns a ``Sample`` of the actuated joints
(``params['joints']``: hip flexion +, knee flexion -, rad, rad/s, rad/s^2) with the feed-forward
joint torque (N m, + in the + angle sense) from the Lagrange models of the current support phase,
scaled by the assist ratio.

- Start: the phase starts at a right heel strike and the gait is blended in from standing upright
  (all angles 0) with a quintic weight w(t) over ``ramp_time_s`` (w, w', w'' continuous: no step in
  position, velocity or acceleration). Stop: at the next stride boundary the gait is blended out
  the same way, then the reference stands.
- Speed and assist ratio changes wait for the next stride boundary, then move to the new value
  over one stride with the same quintic (the phase rate changes continuously, so the velocity
  does too; the acceleration includes the phase-rate change).
- Support while standing: double support, upper body shared equally.
- ``load``: "ground" (default) = the paper's walking human-machine system (single/double support
  models); "suspended" = each leg hanging from a fixed hip (dynamics.SuspendedLeg), the test-stand
  configuration in which the exo walks in the air, which is what the module emulator's plant is.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import params as _params
from .gait import DOUBLE, JOINT_NAMES, GaitReference
from .dynamics import SuspendedLeg
from .requirements import InverseDynamics


def quintic(u):
    """(s, ds/du, d2s/du2) of the C2 blend 10u^3 - 15u^4 + 6u^5 on [0, 1], constant outside."""
    u = min(max(u, 0.0), 1.0)
    return (u**3 * (10 - 15 * u + 6 * u * u), 30 * u * u * (1 - u) ** 2, 60 * u * (1 - u) * (1 - 2 * u))


@dataclass
class Sample:
    t: float
    position: np.ndarray      # rad, params['joints'] order
    velocity: np.ndarray      # rad/s
    acceleration: np.ndarray  # rad/s^2
    effort: np.ndarray        # N m, feed-forward x assist ratio
    phase: float              # 0..1, right heel strike = 0
    support: int              # gait.DOUBLE / SINGLE_RIGHT / SINGLE_LEFT
    walking: bool
    stride: int               # completed strides since start
    blend: float              # 0 standing .. 1 walking
    speed: float              # m/s
    assist: float


class _Transition:
    """A quantity moving from a to b with the quintic over ``duration`` seconds from ``start``."""

    def __init__(self, a, b, start, duration):
        self.a, self.b, self.start, self.duration = a, b, start, duration

    def at(self, t):
        s, ds, dds = quintic((t - self.start) / self.duration)
        d = self.b - self.a
        return self.a + d * s, d * ds / self.duration, d * dds / self.duration**2

    def done(self, t):
        return t >= self.start + self.duration


class WalkReference:
    def __init__(self, p: dict | None = None, speed: float | None = None, assist: float | None = None):
        self.p = p or _params.load()
        mp = self.p["model_node"]
        self.joints = list(self.p["joints"])
        self._cols = [JOINT_NAMES.index(j) for j in self.joints]
        self.ramp_time = float(mp["ramp_time_s"])
        self.load = str(mp.get("load", "ground"))
        if self.load not in ("ground", "suspended"):
            raise ValueError(f"load must be 'ground' or 'suspended', got {self.load!r}")
        self.dynamics = InverseDynamics(self.p)
        self.suspended = SuspendedLeg(self.p)
        self.speed = float(self.p["gait"]["speed_m_s"] if speed is None else speed)
        self.ref = GaitReference.from_parameters(self.p, speed=self.speed)
        self.assist = self._check_assist(mp["assist_ratio"] if assist is None else assist)
        self.t = 0.0
        self.phase = 0.0
        self.stride = 0
        self.walking = False
        self._blend = _Transition(0.0, 0.0, 0.0, 1.0)   # 0 standing, 1 walking
        self._period = _Transition(self.ref.stride_time, self.ref.stride_time, 0.0, 1.0)
        self._assist = _Transition(self.assist, self.assist, 0.0, 1.0)
        self._pending_speed = self._pending_assist = None
        self._stop_requested = False

    # ------------------------------------------------------------------ commands
    @staticmethod
    def _check_assist(a):
        a = float(a)
        if not 0.0 <= a <= 1.0:
            raise ValueError(f"assist ratio must be within 0..1, got {a}")
        return a

    def start(self):
        """Begin walking (a right heel strike now), blending in over ramp_time."""
        if self.walking:
            return
        self.walking, self._stop_requested = True, False
        self.phase, self.stride = 0.0, 0
        self._blend = _Transition(self._blend.at(self.t)[0], 1.0, self.t, self.ramp_time)

    def stop(self):
        """Blend out from the next stride boundary."""
        if self.walking:
            self._stop_requested = True

    def set_speed(self, speed: float):
        GaitReference.from_parameters(self.p, speed=speed)  # validates (ValueError) before accepting
        self._pending_speed = float(speed)

    def set_assist(self, assist: float):
        self._pending_assist = self._check_assist(assist)

    # ------------------------------------------------------------------ time
    def _stride_boundary(self, t):
        self.stride += 1
        if self._pending_speed is not None:
            new = GaitReference.from_parameters(self.p, speed=self._pending_speed)
            T = self._period.at(t)[0]
            self._period = _Transition(T, new.stride_time, t, new.stride_time)
            self.ref, self.speed, self._pending_speed = new, self._pending_speed, None
        if self._pending_assist is not None:
            a = self._assist.at(t)[0]
            self._assist = _Transition(a, self._pending_assist, t, self.ref.stride_time)
            self.assist, self._pending_assist = self._pending_assist, None
        if self._stop_requested:
            self._stop_requested = False
            self._blend = _Transition(self._blend.at(t)[0], 0.0, t, self.ramp_time)

    def step(self, dt: float) -> Sample:
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"time step must be positive, got {dt}")
        self.t += dt
        t = self.t
        T, dT, _ = self._period.at(t)
        rate = 1.0 / T                       # phase per second
        rate_d = -dT / T**2
        w, wd, wdd = self._blend.at(t)
        if self.walking or w > 0.0:
            self.phase += dt * rate
            if self.phase >= 1.0:
                self.phase -= 1.0
                self._stride_boundary(t)
        if self.walking and w == 0.0 and self._blend.done(t) and self._blend.b == 0.0:
            self.walking = False
        g, gd, gdd = self.ref.evaluate_phase(np.array([self.phase]))
        g, gd, gdd = g[0], gd[0], gdd[0]   # d/dphase
        vel_g = gd * rate
        acc_g = gdd * rate**2 + gd * rate_d
        pos = w * g
        vel = w * vel_g + wd * g
        acc = w * acc_g + 2 * wd * vel_g + wdd * g
        support = int(self.ref.support(self.phase)) if w > 0.0 else DOUBLE
        hind = bool(self.ref.hind_leg_is_right(self.phase))
        if self.load == "ground":
            tau = self.dynamics(pos, vel, acc, support, hind)[0]
        else:
            tau = np.zeros_like(pos)
            for leg in ("left", "right"):
                c = [JOINT_NAMES.index(f"{leg}_hip"), JOINT_NAMES.index(f"{leg}_knee")]
                tau[c] = self.suspended.inverse_dynamics(pos[c], vel[c], acc[c])
        a = self._assist.at(t)[0]
        return Sample(t, pos[self._cols], vel[self._cols], acc[self._cols], a * tau[self._cols],
                      self.phase, support, self.walking, self.stride, w, self.speed, a)
