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
- ``load`` (``LOADS``): "ground" (default for a person) = the human-machine system walking with the
  measured ground reaction in the Lagrange model (ground_feed_forward.GroundFeedForward: torso
  following the measured pelvis tilt, forces blended with standing's by the same weight w as the
  motion); "ground_paper" = the paper's pinned-ankle models (single/double support), kept for
  comparison; "suspended" = each leg hanging from a fixed hip (dynamics.SuspendedLeg), the
  test-stand configuration in which the exo walks in the air, which is what the module emulator's
  plant is.
- ``set_load`` waits for the next stride boundary like speed and assist, then cross-fades the
  feed-forward from the old model's to the new one's over one stride with the same quintic (both
  are computed meanwhile), so the effort has no step.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import params as _params
from .gait import DOUBLE, JOINT_NAMES, GaitReference
from .dynamics import SuspendedLeg
from .ground_feed_forward import GroundFeedForward
from .requirements import InverseDynamics

#: Feed-forward models of WalkReference (see the module docstring).
LOADS = ("suspended", "ground", "ground_paper")
#: The assist ratio's range: the scale of the feed-forward torque (0 = none, 1 = the model's).
ASSIST_RANGE = (0.0, 1.0)


def blend_motion(g, gd, gdd, rate, rate_d, w, wd, wdd):
    """(position, velocity, acceleration) of w(t) * g(phase(t)) from g and its phase derivatives
    gd, gdd, the phase rate (1/s) and its derivative, and the blend weight w with its derivatives."""
    vel_g = gd * rate
    acc_g = gdd * rate**2 + gd * rate_d
    return w * g, w * vel_g + wd * g, w * acc_g + 2 * wd * vel_g + wdd * g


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
        self.load = self._check_load(mp.get("load", "ground"))
        self.dynamics = InverseDynamics(self.p)
        self.suspended = SuspendedLeg(self.p)
        self.ground = GroundFeedForward(self.p)
        self._pending_load = None
        self._load_from = self.load                      # the model faded out of, after set_load
        self._load_fade = _Transition(1.0, 1.0, 0.0, 1.0)  # weight of self.load's torque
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
        lo, hi = ASSIST_RANGE
        if not lo <= a <= hi:
            raise ValueError(f"assist ratio must be within {lo:g}..{hi:g}, got {a}")
        return a

    @staticmethod
    def _check_load(load):
        load = str(load)
        if load not in LOADS:
            raise ValueError(f"load must be one of {', '.join(LOADS)}; got {load!r}")
        return load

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

    def set_load(self, load: str):
        """Change the feed-forward model (LOADS) at the next stride boundary (cross-faded)."""
        self._pending_load = self._check_load(load)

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
        if self._pending_load is not None:
            if self._pending_load != self.load:
                self._load_from, self.load = self.load, self._pending_load
                self._load_fade = _Transition(0.0, 1.0, t, self.ref.stride_time)
            self._pending_load = None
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
        blend = (rate, rate_d, w, wd, wdd)
        pos, vel, acc = blend_motion(g[0], gd[0], gdd[0], *blend)   # g, gd, gdd: d/dphase
        support = int(self.ref.support(self.phase)) if w > 0.0 else DOUBLE
        motion = (pos, vel, acc, support, T, blend)
        fade = self._load_fade.at(t)[0]
        tau = self._torque(self.load, *motion)
        if fade < 1.0:
            tau = fade * tau + (1.0 - fade) * self._torque(self._load_from, *motion)
        a = self._assist.at(t)[0]
        return Sample(t, pos[self._cols], vel[self._cols], acc[self._cols], a * tau[self._cols],
                      self.phase, support, self.walking, self.stride, w, self.speed, a)

    def _torque(self, load, pos, vel, acc, support, period, blend):
        """Feed-forward joint torques (6,) JOINT_NAMES, N m, of model ``load`` for this step."""
        if load == "ground_paper":
            return self.dynamics(pos, vel, acc, support, bool(self.ref.hind_leg_is_right(self.phase)))[0]
        if load == "ground":
            torso = blend_motion(*self.ground.torso_phase(self.phase), *blend)
            return self.ground(pos, vel, acc, torso, self.phase, period, blend[2])
        tau = np.zeros_like(pos)
        for leg in ("left", "right"):
            c = [JOINT_NAMES.index(f"{leg}_hip"), JOINT_NAMES.index(f"{leg}_knee")]
            tau[c] = self.suspended.inverse_dynamics(pos[c], vel[c], acc[c])
        return tau
