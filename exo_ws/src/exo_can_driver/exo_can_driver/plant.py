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
    """Hip and knee of one leg; ``step(dt, hip_cmd, knee_cmd)`` with module torque commands (N m)."""

    STOP_K, STOP_D = 20000.0, 100.0   # N m/rad, N m s/rad: a stiff shell (stable at the 1 ms substep)

    def __init__(self, hip: ModuleDrive, knee: ModuleDrive, p: dict | None = None, seed: int = 0,
                 q0=(0.0, 0.0)):
        p = p or model_params.load()
        self.chain = SuspendedLeg(p).chain  # thigh + shank/foot hanging from the hip (exo_model)
        self.linkage = KneeLinkage.from_parameters(p)
        r = p["joint_ranges_deg"]
        self.hip_range = np.deg2rad(r["hip_motion"])
        self.knee_range = np.deg2rad(r["knee_motion"])
        self.hip, self.knee = hip, knee
        self.q = np.array(q0, dtype=float)      # hip, knee (rad)
        self.qd = np.zeros(2)
        self.torque = np.zeros(2)               # module output torques actually produced (N m)
        self.rng = np.random.default_rng(seed)
        self._P, self._g = self.chain.P, self.chain.gvec
        # the linkage maps as dense tables: the plant runs at every SYNC, the closed form costs ~100 us
        self.table = KneeLinkageTable(self.linkage)
        self._noise = iter(())

    # module-side views -------------------------------------------------------------------------
    def _ratio(self, knee: float) -> float:
        return float(self.table.ratio(knee))

    def module_angles(self):
        return self.q[0], float(self.table.motor_angle(self.q[1]))

    def module_speeds(self):
        return self.qd[0], self.qd[1] / self._ratio(self.q[1])

    def measured_torques(self, noise_fraction: float = 0.002):
        """Output torques as the module's sensor reads them (N m): true + Gaussian noise of
        ``noise_fraction`` x max torque (drawn in blocks from the seeded generator)."""
        try:
            n = next(self._noise)
        except StopIteration:
            self._noise = iter(self.rng.normal(0.0, noise_fraction, (1024, 2)).tolist())
            n = next(self._noise)
        return (self.torque[0] + n[0] * self.hip.max_torque_Nm, self.torque[1] + n[1] * self.knee.max_torque_Nm)

    # dynamics -----------------------------------------------------------------------------------
    def _accel(self, q, qd, tau_modules):
        """Joint accelerations. Scalar form of exo_model's two-rod PlanarChain (H, C, g of Eq. 23)
        in joint coordinates: theta = (pi - hip, pi - hip - knee), so M_q = J^T H J, bias = J^T (C thd + g)."""
        P, g = self._P, self._g
        th0, th1 = math.pi - q[0], math.pi - q[0] - q[1]
        thd0, thd1 = -qd[0], -qd[0] - qd[1]
        c, s_ = math.cos(th0 - th1), math.sin(th0 - th1)
        H00, H01, H11 = P[0, 0], P[0, 1] * c, P[1, 1]
        b0 = P[0, 1] * s_ * thd1 * thd1 - g[0] * math.sin(th0)     # (C thd + g)_0
        b1 = -P[0, 1] * s_ * thd0 * thd0 - g[1] * math.sin(th1)    # (C thd + g)_1
        ratio = self._ratio(q[1])
        alpha_d = qd[1] / ratio
        # J = [[-1, 0], [-1, -1]]
        m00 = H00 + 2 * H01 + H11 + self.hip.reflected_inertia
        m01 = H01 + H11
        m11 = H11 + self.knee.reflected_inertia / ratio**2
        fric_h = self.hip.viscous * qd[0] + self.hip.coulomb * math.tanh(qd[0] / 0.01)
        fric_k = self.knee.viscous * alpha_d + self.knee.coulomb * math.tanh(alpha_d / 0.01)
        stop = self._stops(q, qd)
        r0 = tau_modules[0] - fric_h + stop[0] + (b0 + b1)
        r1 = (tau_modules[1] - fric_k) / ratio + stop[1] + b1
        det = m00 * m11 - m01 * m01
        return np.array([(m11 * r0 - m01 * r1) / det, (m00 * r1 - m01 * r0) / det])

    def _stops(self, q, qd):
        out = np.zeros(2)
        for i, (lo, hi) in enumerate((self.hip_range, self.knee_range)):
            if q[i] < lo:
                out[i] = self.STOP_K * (lo - q[i]) - self.STOP_D * min(qd[i], 0.0)
            elif q[i] > hi:
                out[i] = self.STOP_K * (hi - q[i]) - self.STOP_D * max(qd[i], 0.0)
        return out

    def step(self, dt: float, hip_cmd: float, knee_cmd: float, substep: float = 0.001):
        """Advance by dt (s) with module torque commands (N m, output shaft), semi-implicit Euler."""
        cmd = np.array([np.clip(hip_cmd, -self.hip.max_torque_Nm, self.hip.max_torque_Nm),
                        np.clip(knee_cmd, -self.knee.max_torque_Nm, self.knee.max_torque_Nm)])
        lag = np.array([self.hip.torque_lag_s, self.knee.torque_lag_s])
        n = max(1, int(np.ceil(dt / substep)))
        h = dt / n
        for _ in range(n):
            self.torque += (cmd - self.torque) * (1.0 - np.exp(-h / lag))
            self.qd += h * self._accel(self.q, self.qd, self.torque)
            self.q += h * self.qd
