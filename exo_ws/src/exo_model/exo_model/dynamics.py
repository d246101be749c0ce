"""Lagrange dynamics of the human-machine system in the sagittal plane (paper Sec. III.B).

Rods and coordinates (paper Eq. 18-26):
- theta_i is the absolute angle of rod i from the vertical y axis; a rod's points are
  x = sum sin, y = sum cos (Eq. 18): +x forward, +y up. A rod points from its chain-proximal joint
  to its chain-distal joint; d_i (m) is the distance from the chain-proximal joint to its COM.
- Single-leg support, 6 rods from the stance ankle (a pin at the origin): 1 stance shank, 2 stance
  thigh, 3 torso (from the hip; a_3 = 0 because the swing thigh starts at the hip, not at the
  torso's end), 4 swing thigh, 5 swing shank (both pointing down, theta ~ pi), 6 swing foot.
- Relative (joint) coordinates q (Eq. 24): q1 = theta1 (stance ankle, + = shank forward =
  dorsiflexion with the foot flat), q2 = theta2 - theta1 (stance knee, flexion -),
  q3 = theta3 - theta2 (stance hip, flexion +), q4 = theta3 - theta4 + pi (swing hip, flexion +),
  q5 = theta4 - theta5 (swing knee, flexion -), q6 = theta6 - theta5 + pi/2 (swing ankle,
  + = plantarflexion). The Y vector of Eq. 24 is (0, 0, 0, pi, 0, pi/2), as the q definitions
  above require (the printed vector is garbled).
- tau_i (N m) is the generalized force conjugate to q_i: the torque the joint actuator (muscles
  plus module) applies between the two rods, positive in the +q_i sense (Eq. 26,
  tau = X^-T T by virtual work).

Equations: T = H(theta) theta_dd + C(theta, theta_d) theta_d + tau_g(theta) (Eq. 22-23) with
H_ij = p_ij cos(theta_i - theta_j), C_ij = p_ij sin(theta_i - theta_j) theta_d_j. The paper
prints tau_g,i = +g_i sin(theta_i); with the potential energy of Eq. 21 (y = cos, up) the
derivative dE_U/dtheta_i is -g_i sin(theta_i). This module uses the derived sign; the tests check it
against a numerical Euler-Lagrange of the energies written from the COM positions.

Implementation note: cos(theta_i - theta_j) = c_i c_j + s_i s_j, so H theta_dd is
c * (P (c theta_dd)) + s * (P (s theta_dd)): four (N,6)x(6,6) products, no (N,6,6) arrays.
"""
from __future__ import annotations

import numpy as np

from . import segments as _segments

G = 9.81  # m/s^2


class PlanarChain:
    """Serial chain of rods in absolute angles (Eq. 18-23, with a_j selecting which rods carry the
    chain on). m (kg), l (m), d (m), inertia (kg m^2 about the COM), arrays of length n."""

    def __init__(self, m, l, d, inertia, a, g: float = G):
        self.m, self.l, self.d, self.inertia, self.a = (np.asarray(v, dtype=float)
                                                        for v in (m, l, d, inertia, a))
        self.g = float(g)
        n = self.m.size
        if not all(v.shape == (n,) for v in (self.l, self.d, self.inertia, self.a)):
            raise ValueError("m, l, d, inertia and a must be 1-D arrays of the same length")
        below = np.array([self.m[i + 1:].sum() for i in range(n)])  # mass carried beyond rod i
        al = self.a * self.l
        P = np.empty((n, n))
        for i in range(n):
            P[i, i] = self.inertia[i] + self.m[i] * self.d[i] ** 2 + self.a[i] * below[i] * self.l[i] ** 2
            for j in range(i + 1, n):
                P[i, j] = P[j, i] = al[i] * (self.m[j] * self.d[j] + al[j] * below[j])
        self.P = P
        self.gvec = (self.m * self.d + al * below) * self.g  # g_i of Eq. 23, N m

    def mass_matrix(self, theta):
        """H(theta), shape (..., n, n)."""
        th = np.asarray(theta, dtype=float)
        return self.P * np.cos(th[..., :, None] - th[..., None, :])

    def coriolis(self, theta, theta_d):
        """C(theta, theta_d) with C theta_d the velocity-product term, shape (..., n, n)."""
        th, thd = np.asarray(theta, dtype=float), np.asarray(theta_d, dtype=float)
        return self.P * np.sin(th[..., :, None] - th[..., None, :]) * thd[..., None, :]

    def gravity(self, theta):
        """tau_g(theta) = dE_U/dtheta = -g_i sin(theta_i), shape (..., n)."""
        return -self.gvec * np.sin(np.asarray(theta, dtype=float))

    def generalized_forces(self, theta, theta_d, theta_dd):
        """T of Eq. 22 (conjugate to the absolute angles), shape (..., n)."""
        th = np.asarray(theta, dtype=float)
        c, s = np.cos(th), np.sin(th)
        thdd = np.asarray(theta_dd, dtype=float)
        w = np.asarray(theta_d, dtype=float) ** 2
        Pt = self.P  # symmetric
        inertial = c * ((c * thdd) @ Pt) + s * ((s * thdd) @ Pt)
        velocity = s * ((c * w) @ Pt) - c * ((s * w) @ Pt)
        return inertial + velocity - self.gvec * s

    def energy(self, theta, theta_d):
        """(kinetic, potential) energy in J from the same P, for quick checks."""
        th, thd = np.asarray(theta, dtype=float), np.asarray(theta_d, dtype=float)
        ke = 0.5 * np.einsum("...i,...ij,...j->...", thd, self.mass_matrix(th), thd)
        pe = np.sum(self.gvec * np.cos(th), axis=-1)
        return ke, pe


class _RelativeModel:
    """A PlanarChain seen through q = X theta + Y (Eq. 24-26)."""

    X: np.ndarray
    Y: np.ndarray
    A: np.ndarray

    def __init__(self, m, l, d, inertia, g: float = G):
        self.chain = PlanarChain(m, l, d, inertia, self.A, g)
        self.Xinv = np.linalg.inv(self.X)

    def theta_from_q(self, q):
        return (np.asarray(q, dtype=float) - self.Y) @ self.Xinv.T

    def q_from_theta(self, theta):
        return np.asarray(theta, dtype=float) @ self.X.T + self.Y

    def mass_matrix(self, theta):
        return self.chain.mass_matrix(theta)

    def coriolis(self, theta, theta_d):
        return self.chain.coriolis(theta, theta_d)

    def gravity(self, theta):
        return self.chain.gravity(theta)

    def inverse_dynamics(self, q, qd, qdd):
        """Joint torques tau (N m), shape (..., n), for q (rad), qd (rad/s), qdd (rad/s^2) of shape
        (n,) or (N, n): tau_i = sum_j T_j (X^-1)_ji (Eq. 26)."""
        q, qd, qdd = (np.asarray(v, dtype=float) for v in (q, qd, qdd))
        n = self.X.shape[0]
        if q.shape[-1] != n or q.shape != qd.shape or q.shape != qdd.shape:
            raise ValueError(f"q, qd, qdd must have the same shape (..., {n}); got "
                             f"{q.shape}, {qd.shape}, {qdd.shape}")
        theta = self.theta_from_q(q)
        T = self.chain.generalized_forces(theta, qd @ self.Xinv.T, qdd @ self.Xinv.T)
        return T @ self.Xinv


class SingleSupportModel(_RelativeModel):
    """Six-rod single-leg-support model (Eq. 16-26); see the module docstring for q and tau."""

    X = np.array([[1, 0, 0, 0, 0, 0], [-1, 1, 0, 0, 0, 0], [0, -1, 1, 0, 0, 0],
                  [0, 0, 1, -1, 0, 0], [0, 0, 0, 1, -1, 0], [0, 0, 0, 0, -1, 1]], dtype=float)
    Y = np.array([0.0, 0.0, 0.0, np.pi, 0.0, np.pi / 2])
    A = np.array([1.0, 1.0, 0.0, 1.0, 1.0, 1.0])

    @classmethod
    def from_parameters(cls, p: dict | None = None, g: float = G) -> "SingleSupportModel":
        s = _segments.leg_and_torso_segments(p)
        rods = [s["shank"].flipped(), s["thigh"].flipped(), s["torso"], s["thigh"], s["shank"],
                s["foot"]]
        return cls(*_segments.as_arrays(rods), g=g)


class DoubleSupportChain(_RelativeModel):
    """Three-rod chain of one leg in double support (Eq. 29-37): 1 shank, 2 thigh from that leg's
    ankle, 3 the share of the upper body carried by that leg (``split_upper_body``).
    q1 = theta1 (ankle), q2 = theta2 - theta1 (knee, flexion -), q3 = theta3 - theta2 (hip,
    flexion +). ``torso_share`` (0..1) scales the torso's mass and inertia."""

    X = np.array([[1, 0, 0], [-1, 1, 0], [0, -1, 1]], dtype=float)
    Y = np.zeros(3)
    A = np.ones(3)

    @classmethod
    def from_parameters(cls, p: dict | None = None, torso_share: float = 0.5,
                        g: float = G) -> "DoubleSupportChain":
        s = _segments.leg_and_torso_segments(p)
        t = s["torso"]
        torso = _segments.Segment(t.mass * torso_share, t.length, t.com, t.inertia * torso_share)
        return cls(*_segments.as_arrays([s["shank"].flipped(), s["thigh"].flipped(), torso]), g=g)


def split_upper_body(m3, x_front, x_hind):
    """Eq. 27: m3 = m3q + m3h and m3q x3q = m3h x3h, with x3q (x3h) the horizontal distance (m) from
    the front (hind) ankle to the torso COM. Returns (m3q, m3h) in kg; a COM outside the feet puts
    the whole upper body on the nearer leg. The leg nearer the COM carries more."""
    xq, xh = np.abs(np.asarray(x_front, dtype=float)), np.abs(np.asarray(x_hind, dtype=float))
    span = xq + xh
    # feet side by side under the COM (standing): both distances vanish, the legs share equally
    front = np.where(span > 1e-9, np.clip(xh / np.where(span > 1e-9, span, 1.0), 0.0, 1.0), 0.5)
    return m3 * front, m3 * (1.0 - front)


class DoubleSupportModel:
    """Both legs on the ground: two DoubleSupportChain whose torso shares follow Eq. 27 sample by
    sample. Every entry of P and g_i is linear in the torso's mass and inertia, so a chain carrying
    share s of the upper body is the bare leg chain plus s times the upper body's own term:
    exact, and vectorised over samples. The split is quasi-static, as in the paper."""

    def __init__(self, p: dict | None = None, g: float = G):
        self.bare = DoubleSupportChain.from_parameters(p, torso_share=0.0, g=g)
        self.full = DoubleSupportChain.from_parameters(p, torso_share=1.0, g=g)

    def torso_com_x(self, q):
        """Horizontal position (m) of the torso COM relative to the chain's ankle."""
        ch = self.full.chain
        th = self.full.theta_from_q(q)
        return ch.l[0] * np.sin(th[..., 0]) + ch.l[1] * np.sin(th[..., 1]) + ch.d[2] * np.sin(th[..., 2])

    def torso_shares(self, q_front, q_hind):
        """(front, hind) fractions of the upper body by Eq. 27."""
        m3 = self.full.chain.m[2]
        mq, mh = split_upper_body(m3, self.torso_com_x(q_front), self.torso_com_x(q_hind))
        return mq / m3, mh / m3

    def chain_torques(self, q, qd, qdd, share):
        """Torques (N m) of one chain: leg rods with full dynamics, plus the share of the upper
        body as a static load (the paper: in double support the upper body "can be regarded as
        static in uniform linear motion"), i.e. its gravity term only."""
        q = np.asarray(q, dtype=float)
        legs = self.bare.inverse_dynamics(q, qd, qdd)
        zero = np.zeros_like(q)
        torso_static = self.full.inverse_dynamics(q, zero, zero) - self.bare.inverse_dynamics(q, zero, zero)
        return legs + np.asarray(share, dtype=float)[..., None] * torso_static

    def inverse_dynamics(self, q_front, qd_front, qdd_front, q_hind, qd_hind, qdd_hind):
        """(tau_front, tau_hind), each (..., 3): ankle, knee, hip torques (N m) of each leg."""
        front, hind = self.torso_shares(q_front, q_hind)
        return (self.chain_torques(q_front, qd_front, qdd_front, front),
                self.chain_torques(q_hind, qd_hind, qdd_hind, hind))


class SuspendedLeg:
    """One leg hanging from a fixed hip -- the exoskeleton on its test stand, or a leg in swing:
    thigh and shank+foot (the passive ankle held neutral) as a two-rod PlanarChain. Joint
    coordinates q = (hip flexion +, knee flexion -) map to theta = (pi - hip, pi - hip - knee), and
    the joint torques are tau = J^T T with J = d theta / d q (virtual work)."""

    J = np.array([[-1.0, 0.0], [-1.0, -1.0]])

    def __init__(self, p: dict | None = None, g: float = G):
        s = _segments.leg_and_torso_segments(p)
        sh, ft = s["shank"], s["foot"]
        lower = _segments.combine(sh.length, [(sh.mass, sh.com, sh.inertia), (ft.mass, sh.length, ft.inertia)])
        self.chain = PlanarChain(*_segments.as_arrays([s["thigh"], lower]), a=[1.0, 1.0], g=g)

    def theta(self, q):
        q = np.asarray(q, dtype=float)
        return np.stack([np.pi - q[..., 0], np.pi - q[..., 0] - q[..., 1]], axis=-1)

    def inverse_dynamics(self, q, qd, qdd):
        """Joint torques (N m, (..., 2): hip, knee) for q, qd, qdd of shape (..., 2)."""
        T = self.chain.generalized_forces(self.theta(q), np.asarray(qd, dtype=float) @ self.J.T,
                                          np.asarray(qdd, dtype=float) @ self.J.T)
        return T @ self.J
