"""Plant of the module emulator: motor-reduction modules driving one leg of the exoskeleton.

The leg hangs from a fixed hip (the exo on its test stand, or a leg in swing): exo_model's
SuspendedLeg, thigh and shank+foot as a two-rod Lagrange chain with the YAML's segment masses,
driven at the hip by the hip module directly and at the knee by the knee module through the
five-link linkage (exo_model.knee_linkage). Each module adds its reflected rotor inertia
(J_rotor N^2 at its output), viscous and Coulomb friction at its output, a first-order torque
(current-loop) lag and its torque limit. Hard stops (stiff spring-dampers) at the hip motion
range and at the knee's 0 and -90 deg. Coordinates: joint angles in the paper's signs (hip
flexion +, knee flexion -), module output angles: hip = joint, knee = alpha_k. SI throughout.
Deterministic: the only randomness is torque-sensor noise from ``seed``.

The plant runs at every SYNC for every module, in the process (and GIL) of whoever hosts the
emulator -- in the simulated walk the driver's. So it computes in plain floats, not numpy: numpy's
per-call overhead on scalars (~1-3 us per np.interp / np.array / np.clip) was most of its cost.
The knee linkage's maps are exo_model's KneeLinkageTable, read with floats (np.interp's result,
without its overhead), and the module-side views (``module_angles``, ``module_speeds``) are computed once per
step and cached: the state changes only in ``step``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exo_model import params as model_params
from exo_model.dynamics import SuspendedLeg
from exo_model.knee_linkage import KneeLinkage, KneeLinkageTable


@dataclass
class ModuleDrive:
    """Actuator model at the module output shaft."""

    rotor_inertia: float = 2.0e-5   # kg m^2 at the motor
    gear_ratio: float = 100.0
    viscous: float = 0.8            # N m s/rad at the output
    coulomb: float = 0.5            # N m at the output
    torque_lag_s: float = 0.001
    max_torque_Nm: float = 150.0

    @property
    def reflected_inertia(self) -> float:
        return self.rotor_inertia * self.gear_ratio**2


class LegPlant:
    """Hip and knee of one leg; ``step(dt, hip_cmd, knee_cmd)`` with module torque commands (N m).

    State (read-only outside ``step``): ``q`` joint angles (hip, knee; rad), ``qd`` their rates
    (rad/s), ``torque`` the module output torques the drives produce (N m); ``module_angles()``
    (rad) and ``module_speeds()`` (rad/s) at the module output shafts (hip = joint, knee = alpha_k)."""

    STOP_K, STOP_D = 20000.0, 100.0   # N m/rad, N m s/rad: a stiff shell (stable at the 1 ms substep)

    def __init__(self, hip: ModuleDrive, knee: ModuleDrive, p: dict | None = None, seed: int = 0,
                 q0=(0.0, 0.0)):
        p = p or model_params.load()
        self.chain = SuspendedLeg(p).chain  # thigh + shank/foot hanging from the hip (exo_model)
        self.linkage = KneeLinkage.from_parameters(p)
        r = p["joint_ranges_deg"]
        self.hip_range = tuple(np.deg2rad(r["hip_motion"]).tolist())
        self.knee_range = tuple(np.deg2rad(r["knee_motion"]).tolist())
        self.hip, self.knee = hip, knee
        self.rng = np.random.default_rng(seed)
        P, g = self.chain.P, self.chain.gvec
        self._P00, self._P01, self._P11 = float(P[0, 0]), float(P[0, 1]), float(P[1, 1])
        self._g0, self._g1 = float(g[0]), float(g[1])
        # the linkage maps as dense tables (the closed form costs ~100 us), read as plain floats
        self.table = KneeLinkageTable(self.linkage)
        self._motor_angle, self._ratio = self.table.motor_angle, self.table.ratio
        self._lag_h = None                       # substep (s) the torque-lag factors are for
        self._noise = iter(())
        self._set_state(float(q0[0]), float(q0[1]), 0.0, 0.0, 0.0, 0.0)

    def _set_state(self, q0, q1, qd0, qd1, t0, t1, ratio=None):
        self._q0, self._q1, self._qd0, self._qd1, self._t0, self._t1 = q0, q1, qd0, qd1, t0, t1
        self._ratio_now = self._ratio(q1) if ratio is None else ratio   # dq_knee/dalpha at q1
        self._angles = (q0, self._motor_angle(q1))
        self._speeds = (qd0, qd1 / self._ratio_now)

    # state and module-side views (cached per step) ----------------------------------------------
    @property
    def q(self):
        return (self._q0, self._q1)

    @property
    def qd(self):
        return (self._qd0, self._qd1)

    @property
    def torque(self):
        return (self._t0, self._t1)

    def module_angles(self):
        """Module output angles (rad): hip = hip joint angle, knee = alpha_k of the linkage."""
        return self._angles

    def module_speeds(self):
        """Module output speeds (rad/s): hip = hip joint rate, knee = knee rate / linkage ratio."""
        return self._speeds

    def measured_torques(self, noise_fraction: float = 0.002):
        """Output torques as the module's sensor reads them (N m): true + Gaussian noise of
        ``noise_fraction`` x max torque (drawn in blocks from the seeded generator)."""
        try:
            n = next(self._noise)
        except StopIteration:
            self._noise = iter(self.rng.normal(0.0, noise_fraction, (1024, 2)).tolist())
            n = next(self._noise)
        return (self._t0 + n[0] * self.hip.max_torque_Nm, self._t1 + n[1] * self.knee.max_torque_Nm)

    # dynamics -----------------------------------------------------------------------------------
    def accel(self, q, qd, tau_modules):
        """Joint accelerations (rad/s^2) at joint angles ``q`` (rad), rates ``qd`` (rad/s) and
        module output torques ``tau_modules`` (N m)."""
        return self._accel(q[0], q[1], qd[0], qd[1], tau_modules[0], tau_modules[1], self._ratio(q[1]))

    def _accel(self, q0, q1, qd0, qd1, tau0, tau1, ratio):
        """Scalar form of exo_model's two-rod PlanarChain (H, C, g of Eq. 23) in joint coordinates:
        theta = (pi - hip, pi - hip - knee), so M_q = J^T H J, bias = J^T (C thd + g); ``ratio`` is
        the linkage's dq_knee/dalpha at q1."""
        th0, th1 = math.pi - q0, math.pi - q0 - q1
        thd0, thd1 = -qd0, -qd0 - qd1
        c, s_ = math.cos(th0 - th1), math.sin(th0 - th1)
        P01 = self._P01
        H00, H01, H11 = self._P00, P01 * c, self._P11
        b0 = P01 * s_ * thd1 * thd1 - self._g0 * math.sin(th0)     # (C thd + g)_0
        b1 = -P01 * s_ * thd0 * thd0 - self._g1 * math.sin(th1)    # (C thd + g)_1
        hip, knee = self.hip, self.knee
        alpha_d = qd1 / ratio
        # J = [[-1, 0], [-1, -1]]
        m00 = H00 + 2 * H01 + H11 + hip.reflected_inertia
        m01 = H01 + H11
        m11 = H11 + knee.reflected_inertia / ratio**2
        fric_h = hip.viscous * qd0 + hip.coulomb * math.tanh(qd0 / 0.01)
        fric_k = knee.viscous * alpha_d + knee.coulomb * math.tanh(alpha_d / 0.01)
        r0 = tau0 - fric_h + self._stop(q0, qd0, self.hip_range) + (b0 + b1)
        r1 = (tau1 - fric_k) / ratio + self._stop(q1, qd1, self.knee_range) + b1
        det = m00 * m11 - m01 * m01
        return (m11 * r0 - m01 * r1) / det, (m00 * r1 - m01 * r0) / det

    def _stop(self, q, qd, rng):
        """Hard-stop torque (N m, joint side) of one joint beyond its range ``rng`` (rad)."""
        lo, hi = rng
        if q < lo:
            return self.STOP_K * (lo - q) - self.STOP_D * min(qd, 0.0)
        if q > hi:
            return self.STOP_K * (hi - q) - self.STOP_D * max(qd, 0.0)
        return 0.0

    def step(self, dt: float, hip_cmd: float, knee_cmd: float, substep: float = 0.001):
        """Advance by dt (s) with module torque commands (N m, output shaft), semi-implicit Euler."""
        mh, mk = self.hip.max_torque_Nm, self.knee.max_torque_Nm
        c0, c1 = min(max(hip_cmd, -mh), mh), min(max(knee_cmd, -mk), mk)
        n = max(1, math.ceil(dt / substep))
        h = dt / n
        if h != self._lag_h:   # first-order lag over one substep; dt is the SYNC period: rarely changes
            self._lag_h = h
            self._lag = (1.0 - math.exp(-h / self.hip.torque_lag_s), 1.0 - math.exp(-h / self.knee.torque_lag_s))
        a0, a1 = self._lag
        q0, q1, qd0, qd1, t0, t1 = self._q0, self._q1, self._qd0, self._qd1, self._t0, self._t1
        ratio, accel, table = self._ratio_now, self._accel, self._ratio
        for _ in range(n):
            t0 += (c0 - t0) * a0
            t1 += (c1 - t1) * a1
            dd0, dd1 = accel(q0, q1, qd0, qd1, t0, t1, ratio)
            qd0 += h * dd0
            qd1 += h * dd1
            q0 += h * qd0
            q1 += h * qd1
            ratio = table(q1)
        self._set_state(q0, q1, qd0, qd1, t0, t1, ratio)
