"""The "ground" feed-forward: the ground model (ground.py) driven by the gait reference and the
measured loads (ground_loads.py), for the model node (walk.py) and the report (requirements.py).

Centre of pressure -- derived from the published ankle moment, not from a generic heel-to-toe
model. The data set publishes no CoP, but its ankle moment is the moment of its own GRF about the
ankle plus the foot's (small) dynamics, so the CoP is the one point on the floor (h = the ankle
height below the ankle) at which this subject's measured force gives this subject's published
ankle moment through the model's own foot equation:
    tau_ankle = tau_ankle(rho_x = 0) - rho_x F_y   =>   rho_x = (tau_ankle(0) - tau_pub) / F_y.
It is derived once, on the bare subject (``exo=False``, forces and moment x the subject's mass),
at the data's 1 % samples and the source trial's speed, and then applied to the human-machine
system as a geometric property of the gait. Why not a progression model: a generic linear
heel-to-toe CoP does not have this subject's timing, and 1 cm of CoP under 700 N is 7 N m at every
joint above; the derived CoP needs no assumption beyond the ankle height. Where the vertical force
is below ``ground_model.cop_min_grf_N_per_kg`` the quotient is ill-conditioned: the CoP is held at
the nearest sample above it (heel at contact, toe at push-off); the moment there is that small
force times a bounded lever. The derived CoP is checked to progress from heel to toe within the
foot's length (tests). The forces the model uses are filtered (ground_loads.py); their CoP is the
filtered moment of the vertical force about the ankle over the filtered vertical force (a
force-weighted mean of the derived CoPs, ``filtered_cop``). What this costs: the bare subject's ankle torque equals the published one by
construction, so the comparison's independent joints are the knee and the hip.

Forces on the system: the measured GRF per kg x the system mass (human + exo): the exo's weight and
inertia are carried to the ground like the body's (the data have no exo). At a stride time T other
than the source trial's T0 the kinematics are the same curves in time scaled by T/T0, so their
accelerations scale by k = (T0/T)^2; the dynamic part of the forces is scaled the same way (each
foot keeps its measured share of the weight): F_i = k F_i + (1 - k) share_i M g.
Standing (blend 0): each foot carries M g / 2 under the COM; a blend w mixes the two load sets,
the CoP of the mix being the force-weighted mean of the two (both on the floor).
"""
from __future__ import annotations

import numpy as np

from . import params as _params
from .gait import JOINT_NAMES, LEGS, GaitReference
from .ground import GroundModel, GroundResult
from .ground_loads import MeasuredLoads, periodic_pchip


def _nearest_valid(values, valid):
    """values with each invalid entry replaced by the circularly nearest valid one."""
    idx = np.flatnonzero(valid)
    n = values.size
    out = values.copy()
    for i in np.flatnonzero(~valid):
        d = np.abs(idx - i)
        out[i] = values[idx[np.argmin(np.minimum(d, n - d))]]
    return out


def derive_cop(p: dict, loads: MeasuredLoads, model: GroundModel) -> dict:
    """CoP offset rho_x (m, + ahead of the ankle) per leg at its own cycle's samples (n,), from
    the published ankle moment and the measured (unfiltered) force; ``model`` should be the bare
    subject's (see module docstring). ``filtered_cop`` turns it into the filtered forces' CoP."""
    ref = GaitReference.from_parameters(p, speed=float(p["gait"]["source_speed_m_s"]))
    T = ref.stride_time
    n = loads.samples
    threshold = float(p["ground_model"]["cop_min_grf_N_per_kg"])
    out = {}
    for i, leg in enumerate(LEGS):
        ph = np.mod(np.arange(n) / n + loads.offset[leg], 1.0)   # this leg's samples, right phase
        pos, vel, acc = (a.reshape(-1, 2, 3) for a in ref.evaluate(ph * T, clip=False))
        th, d1, d2 = loads.torso_phase(ph)
        force = np.stack([loads.raw_grf(l)[np.round(loads.leg_phase(l, ph) * n).astype(int) % n]
                          for l in LEGS], axis=-2) * model.mass
        rho = np.zeros_like(force)
        rho[..., 1] = -model.ankle_height
        tau0 = model.inverse_dynamics(pos, vel, acc, (th, d1 / T, d2 / T**2), force, rho).tau[:, i, 2]
        pub = loads.moment[leg]["ankle"] * model.mass
        fy = force[:, i, 1]
        valid = fy > threshold * model.mass
        out[leg] = _nearest_valid(np.where(valid, (tau0 - pub) / np.where(valid, fy, 1.0), 0.0), valid)
    return out


def filtered_cop(loads: MeasuredLoads, cop: dict) -> dict:
    """The CoP of the filtered forces: the filtered moment of the vertical force about the ankle
    over the filtered vertical force, i.e. a force-weighted mean of the measured CoPs over the
    filter's width (so it stays within their range); held where the filtered force is zero."""
    out = {}
    for leg, rho in cop.items():
        fy = loads.raw_grf(leg)[:, 1]
        num, den = loads.lowpass(rho * fy), loads.lowpass(fy)
        valid = den > 1e-9
        out[leg] = _nearest_valid(np.where(valid, num / np.where(valid, den, 1.0), 0.0), valid)
    return out


class GroundFeedForward:
    """Joint torques of the ground model for the reference's joint motion at a phase of the gait.
    ``exo=False``: the bare subject (its CoP is the same derived CoP)."""

    def __init__(self, p: dict | None = None, exo: bool = True):
        p = p or _params.load()
        self.loads = MeasuredLoads(p)
        self.model = GroundModel(p, exo=exo)
        bare = self.model if not exo else GroundModel(p, exo=False)
        self.measured_cop = derive_cop(p, self.loads, bare)
        self.cop_samples = filtered_cop(self.loads, self.measured_cop)
        self._cop = {leg: periodic_pchip(v) for leg, v in self.cop_samples.items()}
        q0 = np.zeros((2, 3))
        self.stand_cop = self.model.com_offset(q0, 0.0) - self.model.ankle_position(q0)[:, 0]  # (2,)

    def torso_phase(self, phase):
        """Torso angle (rad) and d/dphase, d2/dphase2 (see MeasuredLoads.torso_phase)."""
        return self.loads.torso_phase(phase)

    def loads_at(self, phase, period, blend=1.0):
        """(force (..., 2, 2) N, rho (..., 2, 2) m) per leg at right-cycle phases, stride time
        ``period`` (s) and walking blend (0 standing .. 1 walking); see the module docstring."""
        ph = np.asarray(phase, dtype=float)
        M, g = self.model.mass, self.model.g
        f = np.stack([self.loads.grf_per_kg(leg, ph) for leg in LEGS], axis=-2) * M
        k = (self.loads.source_stride_time / np.asarray(period, dtype=float)) ** 2
        k = np.asarray(k)[..., None, None]
        total = np.sum(f[..., 1], axis=-1, keepdims=True)
        share = f[..., 1] / np.where(total > 0, total, 1.0)
        weight = np.zeros_like(f)
        weight[..., 1] = share * M * g
        f = k * f + (1.0 - k) * weight
        rho_w = np.stack([self._cop[leg](self.loads.leg_phase(leg, ph)) for leg in LEGS], axis=-1)
        w = np.asarray(blend, dtype=float)[..., None]
        fy_w, fy_s = w * f[..., 1], (1.0 - w) * 0.5 * M * g
        fy = fy_w + fy_s
        rho_x = np.where(fy > 0, (fy_w * rho_w + fy_s * self.stand_cop) / np.where(fy > 0, fy, 1.0), rho_w)
        force = np.stack([w * f[..., 0], fy], axis=-1)
        rho = np.stack([rho_x, np.full_like(rho_x, -self.model.ankle_height)], axis=-1)
        return force, rho

    def solve(self, pos, vel, acc, torso, phase, period, blend=1.0) -> GroundResult:
        """GroundResult for joint motion (..., 6) in JOINT_NAMES columns (rad, rad/s, rad/s^2),
        torso (theta, theta_d, theta_dd), phase, stride time (s) and blend as in ``loads_at``."""
        force, rho = self.loads_at(phase, period, blend)
        shape = np.shape(pos)[:-1] + (2, 3)
        q, qd, qdd = (np.reshape(a, shape) for a in (pos, vel, acc))
        return self.model.inverse_dynamics(q, qd, qdd, torso, force, rho)

    def __call__(self, pos, vel, acc, torso, phase, period, blend=1.0):
        """Joint torques (..., 6) in JOINT_NAMES columns, N m."""
        tau = self.solve(pos, vel, acc, torso, phase, period, blend).tau
        return tau.reshape(tau.shape[:-2] + (len(JOINT_NAMES),))
