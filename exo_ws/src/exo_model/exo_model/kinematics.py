"""D-H kinematics of the human-machine chain (paper Eq. 1-10) and the swing-ankle workspace (Fig. 4).

D-H convention (Craig's modified form, Eq. 1):
    T(i-1 -> i) = Rot_x(alpha_{i-1}) Trans_x(l_{i-1}) Rot_z(theta_i) Trans_z(h_i).
Eq. 2 as printed has h_i in both translation rows; the product above gives (-s_alpha h, c_alpha h),
which this module uses (all planar joints here have alpha = 0 and h = 0, where both agree).

Frame of the paper (Sec. III.C: "x axis ... the vertical direction", "y ... the forward
direction"): O0 at the stance ankle, x0 vertical up, y0 forward, so a D-H joint angle turns from
the vertical towards the front -- the same sense as the dynamics' theta (dynamics.py). Chain
(Eq. 3-8): rod 1 stance shank (l1 = ankle_knee), rod 2 stance thigh (l2 = knee_hip), joint 3 at the
hip sets the torso direction, rod 3 has zero length (Eq. 6), rod 4 swing thigh, rod 5 swing shank;
O6 is the swing ankle (Eq. 9-10: x6 = l1 c1 + l2 c12 + l4 c1234 + l5 c12345, y6 likewise with s).

D-H joint angles from the anatomical angles (rad; hip flexion +, knee flexion -): ``dh_angles``.
REP-103 outputs (x forward, z up) are given by ``to_rep103``.
"""
from __future__ import annotations

import numpy as np

from . import params as _params


def dh_transform(alpha, l, theta, h):
    """Homogeneous transform (..., 4, 4) of Eq. 1 for arrays of alpha_{i-1}, l_{i-1}, theta_i, h_i."""
    alpha, l, theta, h = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (alpha, l, theta, h)))
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    T = np.zeros(alpha.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 3] = ct, -st, l
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = st * ca, ct * ca, -sa, -sa * h
    T[..., 2, 0], T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = st * sa, ct * sa, ca, ca * h
    T[..., 3, 3] = 1.0
    return T


def chain_transform(alphas, lengths, thetas, offsets=None):
    """Product 0T1 1T2 ... of a D-H chain; thetas (..., n), the rest (n,). Returns (..., 4, 4)."""
    thetas = np.asarray(thetas, dtype=float)
    n = thetas.shape[-1]
    offsets = np.zeros(n) if offsets is None else offsets
    Ts = dh_transform(alphas, lengths, thetas, offsets)
    out = Ts[..., 0, :, :]
    for i in range(1, n):
        out = out @ Ts[..., i, :, :]
    return out


class LegChain:
    """The planar six-joint chain of Eq. 3-8 with the exoskeleton's link lengths (m)."""

    def __init__(self, shank: float, thigh: float):
        self.shank, self.thigh = float(shank), float(thigh)
        # l_{i-1} of joints 1..6: 0, l1, l2, 0 (torso, Eq. 6), l4, l5 (Eq. 3-8)
        self.lengths = np.array([0.0, shank, thigh, 0.0, thigh, shank])
        self.alphas = np.zeros(6)

    @classmethod
    def from_parameters(cls, p: dict | None = None) -> "LegChain":
        L = (p or _params.load())["exo"]["link_lengths_m"]
        return cls(L["ankle_knee"], L["knee_hip"])

    @staticmethod
    def dh_angles(stance_shank, stance_knee, stance_hip, swing_hip, swing_knee):
        """D-H joint angles (..., 6) from anatomical angles (rad): stance_shank = stance shank from
        the vertical (+ forward), knees flexion -, hips flexion + relative to the torso. In the
        dynamics' coordinates these are (q1, q2, q3, pi - q4, -q5, 0): the D-H angle is the turn from
        one rod's direction to the next; joint 6 (swing ankle) is set to 0."""
        b = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in
                                  (stance_shank, stance_knee, stance_hip, swing_hip, swing_knee)))
        s_shank, s_knee, s_hip, w_hip, w_knee = b
        # th3 turns from the stance thigh to the torso (= stance hip flexion), th4 from the torso to
        # the swing thigh, which points down: pi - hip flexion; th5 turns back in knee flexion.
        return np.stack([s_shank, s_knee, s_hip, np.pi - w_hip, -w_knee, np.zeros_like(s_hip)], axis=-1)

    def frames(self, thetas):
        """Origins of frames 1..6 in frame 0 (..., 6, 2) as (x vertical, y forward), m."""
        thetas = np.asarray(thetas, dtype=float)
        Ts = dh_transform(self.alphas, self.lengths, thetas, np.zeros(6))
        out, T = [], Ts[..., 0, :, :]
        out.append(T[..., :2, 3])
        for i in range(1, 6):
            T = T @ Ts[..., i, :, :]
            out.append(T[..., :2, 3])
        return np.stack(out, axis=-2)

    def swing_ankle(self, thetas):
        """Swing-ankle position (x vertical, y forward) in m relative to the stance ankle, Eq. 10."""
        return chain_transform(self.alphas, self.lengths, thetas)[..., :2, 3]


def to_rep103(xy_paper):
    """(x vertical, y forward) of the paper's frame -> (x forward, z up) of REP-103."""
    xy = np.asarray(xy_paper, dtype=float)
    return np.stack([xy[..., 1], xy[..., 0]], axis=-1)


def ankle_workspace(p: dict | None = None, n: int = 61) -> dict:
    """Swing-ankle positions over the Table 1 motion ranges of the swing hip (100..-30 deg) and knee
    (0..-90 deg), stance leg straight and vertical, torso upright (the paper's Fig. 4). Returns a
    dict with ``hip_rad``, ``knee_rad`` grids (n, n) and ``forward_m``, ``up_m`` of the ankle
    relative to the hip (REP-103 sense: + forward, + up)."""
    p = p or _params.load()
    r = p["joint_ranges_deg"]
    chain = LegChain.from_parameters(p)
    hip, knee = np.meshgrid(np.deg2rad(np.linspace(*r["hip_motion"], n)),
                            np.deg2rad(np.linspace(*r["knee_motion"], n)), indexing="ij")
    th = chain.dh_angles(0.0, 0.0, 0.0, hip, knee)
    rel = to_rep103(chain.swing_ankle(th)) - np.array([0.0, chain.shank + chain.thigh])
    return {"hip_rad": hip, "knee_rad": knee, "forward_m": rel[..., 0], "up_m": rel[..., 1]}
