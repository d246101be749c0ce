"""Walking on the ground: the Lagrange model of the whole human-machine body with the measured ground
reaction force of each stance foot as an external force (issue 14).

    tau = H(q) qdd + C(q, qd) qd + G(q) - J_c(q)^T F_grf

Bodies and coordinates (absolute angles theta from the vertical, + turning from up towards forward,
points x = sum l sin(theta), y = sum l cos(theta) as in dynamics.py; +x forward, +y up):
- a floating base b = (x, y), the hip point (both hips coincide in the sagittal plane, as in the
  paper); the torso, a rod up from the hip at theta_t (+ = leaning forward);
- per leg a serial chain hanging from b: thigh (theta_1 = pi - hip), shank (theta_2 = theta_1 -
  knee), foot (theta_3 = theta_2 - pi/2 - ankle), with hip = thigh from the vertical (+ flexion, the
  gait reference's hip), knee (flexion -), ankle (+ dorsiflexion; the foot points forward, at right
  angles to the shank at 0).
The Lagrangian is that of PlanarChain for each branch (torso; thigh-shank-foot per leg; no body is
in two branches, so P is block diagonal) plus the base: with s_j = sum_k m_k lambda_kj (lambda_kj
= l_j for a body k beyond rod j, d_j for k = j; s_j g is PlanarChain.gvec)
    H_bb = M I,   H_bj = s_j e'(theta_j),   e(theta) = (sin, cos), e' = (cos, -sin),
and the base velocity drops out of every velocity-product term (translation invariance).

External forces: foot i carries F_i = (F_x, F_y) (N) at its centre of pressure, the point at
rho_i = (rho_x, -h) (m) from its ankle, h = the ankle height (exo link l1 = 0.066 m). Virtual work
F . dr_c gives (J_c^T F) = F for the base, l_j e'(theta_j) . F for the thigh and shank of that
leg, rho_y F_x - rho_x F_y for its foot (rho turns with the foot: d rho/d theta = (rho_y, -rho_x)).

Solved as a biomechanist's inverse dynamics is: the two base rows are Newton's law for the whole
body, M a_com = sum F + M g, solved for the base (hip) acceleration, so the hip moves as the measured
forces make it move; the joint rows give the joint torques -- the moment balance of everything
distal to the joint, i.e. the bottom-up recursion from the foot (tests: an independent Newton-Euler
recursion); the torso row is left over: ``torso_residual`` (N m), the moment a torso following its
measured motion would miss -- the closure error of data and model (3-D data, 2-D model).

Joint torques (virtual work with theta_1 = pi - hip + (torso held), etc.): tau_hip = -(T_1 + T_2 +
T_3), tau_knee = -(T_2 + T_3), tau_ankle = -T_3 (N m, + in the + angle sense), T the generalized
forces of the absolute angles. tau_hip is the moment between pelvis and thigh whether the hip angle
is counted from the torso or from the vertical (both move the same three rods with the base held).
"""
from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from . import params as _params
from . import segments as _segments
from .dynamics import G, PlanarChain


def human_only(p: dict) -> dict:
    """A copy of the parameters with every exo part mass set to zero: the bare subject."""
    q = copy.deepcopy(p)
    q["exo"]["part_masses_kg"] = {k: 0.0 for k in q["exo"]["part_masses_kg"]}
    return q


def leg_angles(q):
    """Absolute angles (..., 3) of thigh, shank, foot from (hip, knee, ankle) (..., 3); the map is
    affine with a constant Jacobian (``LEG_JACOBIAN``), so rates map by the same matrix."""
    q = np.asarray(q, dtype=float)
    return q @ LEG_JACOBIAN.T + np.array([np.pi, np.pi, np.pi / 2])


#: d theta / d (hip, knee, ankle) of one leg.
LEG_JACOBIAN = np.array([[-1.0, 0.0, 0.0], [-1.0, -1.0, 0.0], [-1.0, -1.0, -1.0]])


@dataclass
class GroundResult:
    tau: np.ndarray             # (..., 2, 3) N m: [left, right] x [hip, knee, ankle]
    base_acc: np.ndarray        # (..., 2) m/s^2, hip point (x forward, y up)
    torso_residual: np.ndarray  # (...,) N m, generalized force the torso row misses


class GroundModel:
    """The floating-base Lagrange model above. ``exo=False`` drops every exo part (the bare
    subject, for the comparison with the published human moments)."""

    def __init__(self, p: dict | None = None, exo: bool = True, g: float = G):
        p = p or _params.load()
        p = p if exo else human_only(p)
        s = _segments.leg_and_torso_segments(p)
        self.leg = PlanarChain(*_segments.as_arrays([s["thigh"], s["shank"], s["foot"]]), a=[1, 1, 1], g=g)
        self.torso = PlanarChain(*_segments.as_arrays([s["torso"]]), a=[0.0], g=g)
        self.mass = float(self.torso.m.sum() + 2 * self.leg.m.sum())
        self.g = float(g)
        self.s_leg, self.s_torso = self.leg.gvec / g, self.torso.gvec / g  # kg m
        self.ankle_height = float(p["exo"]["link_lengths_m"]["foot_ankle"])

    # -------------------------------------------------------------- pieces of the equations
    def _branch_kinematic_sum(self, s, th, thd, thdd):
        """sum_j s_j (e'(theta_j) thdd_j - e(theta_j) thd_j^2), (..., 2): the base rows' share of
        one branch (the mass-weighted acceleration of its bodies relative to the base)."""
        c, sn = np.cos(th), np.sin(th)
        ax = np.sum(s * (c * thdd - sn * thd**2), axis=-1)
        ay = np.sum(s * (-sn * thdd - c * thd**2), axis=-1)
        return np.stack([ax, ay], axis=-1)

    def contact_generalized_forces(self, th_leg, force, rho):
        """(J_c^T F) for the three absolute angles of each leg, (..., 2, 3); force and rho
        (..., 2, 2) per leg: (F_x, F_y) in N and (rho_x, rho_y) in m."""
        Fx, Fy = force[..., 0], force[..., 1]
        l = self.leg.l
        q1 = l[0] * (np.cos(th_leg[..., 0]) * Fx - np.sin(th_leg[..., 0]) * Fy)
        q2 = l[1] * (np.cos(th_leg[..., 1]) * Fx - np.sin(th_leg[..., 1]) * Fy)
        q3 = rho[..., 1] * Fx - rho[..., 0] * Fy
        return np.stack([q1, q2, q3], axis=-1)

    def base_acceleration(self, th_leg, thd_leg, thdd_leg, torso, force):
        """Hip-point acceleration (..., 2) that satisfies the base rows (Newton, whole body)."""
        th_t, thd_t, thdd_t = (np.asarray(v, dtype=float)[..., None] for v in torso)
        rel = (self._branch_kinematic_sum(self.s_leg, th_leg, thd_leg, thdd_leg).sum(axis=-2)
               + self._branch_kinematic_sum(self.s_torso, th_t, thd_t, thdd_t))
        return (np.sum(force, axis=-2) - rel) / self.mass - np.array([0.0, self.g])

    def inverse_dynamics(self, q, qd, qdd, torso, force, rho, base_acc=None) -> GroundResult:
        """Joint torques of both legs.

        q, qd, qdd: (..., 2, 3) [left, right] x [hip, knee, ankle] (rad, rad/s, rad/s^2);
        torso: (theta, theta_d, theta_dd) arrays (...,) of the torso from the vertical;
        force, rho: (..., 2, 2) per leg, N and m (see module docstring);
        base_acc: (..., 2) m/s^2 to impose the hip's acceleration instead of solving Newton's law
        (then the base rows carry a residual; used by the tests)."""
        q, qd, qdd, force, rho = (np.asarray(v, dtype=float) for v in (q, qd, qdd, force, rho))
        th = leg_angles(q)
        thd, thdd = qd @ LEG_JACOBIAN.T, qdd @ LEG_JACOBIAN.T
        if base_acc is None:
            base_acc = self.base_acceleration(th, thd, thdd, torso, force)
        a = np.asarray(base_acc, dtype=float)
        ax, ay = a[..., None, 0:1], a[..., None, 1:2]
        coupling = self.s_leg * (np.cos(th) * ax - np.sin(th) * ay)      # H_jb a_b
        T = self.leg.generalized_forces(th, thd, thdd) + coupling - self.contact_generalized_forces(th, force, rho)
        tau = -np.flip(np.cumsum(np.flip(T, -1), axis=-1), -1)           # -(T1+T2+T3), -(T2+T3), -T3
        th_t, thd_t, thdd_t = (np.asarray(v, dtype=float)[..., None] for v in torso)
        Tt = (self.torso.generalized_forces(th_t, thd_t, thdd_t)
              + self.s_torso * (np.cos(th_t) * a[..., 0:1] - np.sin(th_t) * a[..., 1:2]))[..., 0]
        return GroundResult(tau, a, Tt - tau[..., 0, 0] - tau[..., 1, 0])

    def com_offset(self, q, torso_angle):
        """Horizontal position (m) of the whole body's COM relative to the hip point, for a pose
        q (..., 2, 3) and torso angle (...,): where the CoP must be to stand still."""
        th = leg_angles(q)
        x = np.sum(self.s_leg * np.sin(th), axis=(-1, -2)) + self.s_torso[0] * np.sin(torso_angle)
        return x / self.mass

    def ankle_position(self, q):
        """Ankle position (..., 2, 2) of each leg relative to the hip point (x forward, y up), m."""
        th = leg_angles(q)[..., :2]
        l = self.leg.l[:2]
        return np.stack([np.sum(l * np.sin(th), -1), np.sum(l * np.cos(th), -1)], axis=-1)
