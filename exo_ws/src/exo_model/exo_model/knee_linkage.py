"""Geared five-link polycentric knee of the paper (Eq. 11-15, Fig. 5), exact kinematics and statics.

Frame and conventions (all lengths m, angles rad):
- Planar frame fixed to the thigh, origin at A (the output shaft of the knee motor-reduction module,
  mid-thigh). x points from A to B (down the thigh towards the knee), y points anterior, so a
  positive angle turns from "down the thigh" towards the front.
- B: centre of gear R1, fixed to the thigh. C: centre of gear R2, fixed to the calf, R1 = R2, so
  l_BC = 2 R and the line BC turns by theta_k / 2 when the calf turns by theta_k (Eq. 13).
- Knee angle theta_k: calf orientation relative to the thigh, 0 = straight, flexion NEGATIVE (the
  calf swings posterior, towards -y).
- E: point of the calf (rigid with R2): C + l_CE (cos(theta_k + zeta2), sin(theta_k + zeta2)), with
  l_CE = hypot(l_CD, l_DE), zeta2 = atan(l_DE / l_CD) (Eq. 11-12).
- Crank AF is fixed to the module output. Its absolute angle is the "crank angle"
  alpha_k + zeta1, where alpha_k is the module output angle ("motor angle", 0 with the knee
  straight) and zeta1 the mounting angle. F = l_AF (cos(crank), sin(crank)).
- Coupler EF has constant length l_EF (Eq. 14-15): the loop closure is
  f(theta_k, alpha_k) = |E(theta_k) - F(alpha_k)|^2 - l_EF^2 = 0.

"Motor side" is the module output shaft (rod AF). Torques: knee_torque acts on the calf relative
to the thigh, positive in the +theta_k sense (extension); motor torque acts on AF, positive in the
+alpha_k sense. The authoritative torque map is virtual work with the exact Jacobian of the loop
closure (``motor_torque``/``knee_torque``); ``paper_statics_motor_torque`` keeps the paper's
Eq. 38-41 for comparison only (see its docstring for where and why it differs).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import params as _params


#: Knee angles (rad) the maps accept: the 0..-90 deg motion range with a margin for overshoot.
KNEE_DOMAIN = (np.deg2rad(-105.0), np.deg2rad(10.0))
#: A geometry is refused whose transmission angle comes closer than this to 0 or 180 deg over the
#: motion range (the chosen one keeps within 40..140 deg; at 20 deg the module needs ~3 x the
#: torque it needs at 90 deg for the same knee torque, 1 / sin 20 deg)
MIN_TRANSMISSION_DEG = 20.0


@dataclass(frozen=True)
class KneeLinkage:
    """Geometry of the knee mechanism; see the module docstring for the frame. Lengths in m."""

    l_AB: float
    l_BC: float
    l_CD: float
    l_DE: float
    l_AF: float
    l_EF: float
    zeta1: float  # rad, crank angle when alpha_k = 0 (knee straight)
    branch: int = 1  # assembly mode of the A-F-E dyad: sign of cross(F - A, E - F)

    # ------------------------------------------------------------------ construction
    @classmethod
    def default(cls) -> "KneeLinkage":
        """The geometry of ``config/exo_model.yaml`` (``knee_linkage``)."""
        return cls.from_parameters(_params.load())

    @classmethod
    def from_parameters(cls, p: dict) -> "KneeLinkage":
        k = p["knee_linkage"]
        return cls.from_lengths(k["l_AB_m"], k["l_BC_m"], k["l_CD_m"], k["l_DE_m"],
                                k["l_AF_m"], np.deg2rad(k["zeta1_deg"]))

    @classmethod
    def from_lengths(cls, l_AB, l_BC, l_CD, l_DE, l_AF, zeta1) -> "KneeLinkage":
        """Close the loop with the knee straight and the crank at zeta1: that fixes l_EF and the
        assembly branch, so the map starts at motor angle 0 exactly."""
        probe = cls(l_AB, l_BC, l_CD, l_DE, l_AF, 1.0, zeta1, 1)
        E = probe.point_E(0.0)
        F = l_AF * np.array([np.cos(zeta1), np.sin(zeta1)])
        l_EF = float(np.hypot(*(E - F)))
        branch = 1 if _cross(F, E - F) >= 0 else -1
        return cls(float(l_AB), float(l_BC), float(l_CD), float(l_DE), float(l_AF), l_EF,
                   float(zeta1), branch)

    # ------------------------------------------------------------------ points
    @property
    def l_CE(self) -> float:
        return float(np.hypot(self.l_CD, self.l_DE))

    @property
    def zeta2(self) -> float:
        return float(np.arctan2(self.l_DE, self.l_CD))

    def point_B(self) -> np.ndarray:
        return np.array([self.l_AB, 0.0])

    def point_C(self, knee_angle):
        h = 0.5 * np.asarray(knee_angle, dtype=float)
        return np.stack([self.l_AB + self.l_BC * np.cos(h), self.l_BC * np.sin(h)], axis=-1)

    def point_E(self, knee_angle):
        t = np.asarray(knee_angle, dtype=float)
        a = t + self.zeta2
        return self.point_C(t) + self.l_CE * np.stack([np.cos(a), np.sin(a)], axis=-1)

    def point_F(self, crank_angle):
        c = np.asarray(crank_angle, dtype=float)
        return self.l_AF * np.stack([np.cos(c), np.sin(c)], axis=-1)

    def _dE(self, knee_angle):
        """dE/dtheta_k."""
        t = np.asarray(knee_angle, dtype=float)
        h, a = 0.5 * t, t + self.zeta2
        return np.stack([-0.5 * self.l_BC * np.sin(h) - self.l_CE * np.sin(a),
                         0.5 * self.l_BC * np.cos(h) + self.l_CE * np.cos(a)], axis=-1)

    # ------------------------------------------------------------------ position maps
    def crank_angle(self, knee_angle):
        """Absolute angle of rod AF, alpha_k + zeta1 (rad), for a knee angle (rad).

        Closed form: F lies on the circle |F| = l_AF and at l_EF from E. Raises ValueError where
        the loop cannot close (knee angle outside what the geometry can reach)."""
        t = np.asarray(knee_angle, dtype=float)
        if not np.all(np.isfinite(t)) or np.any(t < KNEE_DOMAIN[0]) or np.any(t > KNEE_DOMAIN[1]):
            raise ValueError(f"knee angle outside [{KNEE_DOMAIN[0]:.2f}, {KNEE_DOMAIN[1]:.2f}] rad "
                             "(or not finite): knee angles are in rad, flexion negative, and the "
                             "mechanism's motion range is 0..-90 deg")
        E = self.point_E(t)
        r = np.hypot(E[..., 0], E[..., 1])
        cos_arg = (r**2 + self.l_AF**2 - self.l_EF**2) / (2.0 * r * self.l_AF)
        if np.any(np.abs(cos_arg) > 1.0 + 1e-12):
            raise ValueError("knee angle out of the linkage's reach (the loop cannot close); "
                             "check the geometry in the parameter file")
        # Choose the solution with cross(F, E - F) of the assembly branch sign.
        phi = np.arctan2(E[..., 1], E[..., 0])
        return phi - self.branch * np.arccos(np.clip(cos_arg, -1.0, 1.0))

    def motor_angle(self, knee_angle):
        """Module output angle alpha_k (rad): 0 with the knee straight, negative in flexion."""
        return self.crank_angle(knee_angle) - self.zeta1

    def ratio(self, knee_angle):
        """d theta_k / d alpha_k (dimensionless) from the implicit-function theorem on f = 0:
        ratio = -f_alpha / f_theta, the exact Jacobian of the loop closure."""
        t = np.asarray(knee_angle, dtype=float)
        c = self.crank_angle(t)
        d = self.point_E(t) - self.point_F(c)
        f_theta = 2.0 * np.sum(d * self._dE(t), axis=-1)
        dF = self.l_AF * np.stack([-np.sin(c), np.cos(c)], axis=-1)
        f_alpha = -2.0 * np.sum(d * dF, axis=-1)
        return -f_alpha / f_theta

    def knee_angle(self, motor_angle, tol: float = 1e-12, max_iter: int = 30):
        """Inverse map alpha_k -> theta_k (rad), vectorised Newton iteration on the closed-form
        forward map (start from a dense table over the motion range, quadratic convergence)."""
        a = np.asarray(motor_angle, dtype=float)
        grid = np.linspace(KNEE_DOMAIN[1], KNEE_DOMAIN[0], 461)
        table = self.motor_angle(grid)
        order = np.argsort(table)
        t = np.interp(a, table[order], grid[order])
        for _ in range(max_iter):
            step = (self.motor_angle(t) - a) * self.ratio(t)
            t = t - step
            if np.all(np.abs(step) < tol):
                break
        return t

    # ------------------------------------------------------------------ torque and speed maps
    def motor_torque(self, knee_angle, knee_torque):
        """Module output torque (N m) that holds/produces ``knee_torque`` (N m) at the knee.
        Virtual work on the ideal (massless, frictionless) linkage: tau_m d alpha = tau_k d theta,
        so tau_m = tau_k * (d theta_k / d alpha_k)."""
        return np.asarray(knee_torque, dtype=float) * self.ratio(knee_angle)

    def knee_torque(self, knee_angle, motor_torque):
        """Knee torque (N m) produced by a module output torque (N m); inverse of motor_torque."""
        return np.asarray(motor_torque, dtype=float) / self.ratio(knee_angle)

    def motor_speed(self, knee_angle, knee_speed):
        """Module output speed (rad/s) for a knee speed (rad/s): alpha_dot = theta_dot / ratio."""
        return np.asarray(knee_speed, dtype=float) / self.ratio(knee_angle)

    def knee_speed(self, knee_angle, motor_speed):
        """Knee speed (rad/s) for a module output speed (rad/s)."""
        return np.asarray(motor_speed, dtype=float) * self.ratio(knee_angle)

    # ------------------------------------------------------------------ mechanism quality
    def instant_center(self, knee_angle):
        """Instantaneous centre of rotation of the calf relative to the thigh (m, linkage frame).

        R2 rolls on R1 without slip, so the calf's velocity is zero at the gear contact point,
        the midpoint of BC for equal gears: B + (l_BC/2)(cos theta_k/2, sin theta_k/2)."""
        h = 0.5 * np.asarray(knee_angle, dtype=float)
        return np.stack([self.l_AB + 0.5 * self.l_BC * np.cos(h), 0.5 * self.l_BC * np.sin(h)],
                        axis=-1)

    def transmission_angle(self, knee_angle):
        """Output transmission angle (rad): angle between coupler EF and the lever from the calf's
        instant centre to E. 90 deg transmits best; 0 or 180 deg is a dead point."""
        t = np.asarray(knee_angle, dtype=float)
        E = self.point_E(t)
        return _angle_between(self.point_F(self.crank_angle(t)) - E, E - self.instant_center(t))

    def crank_coupler_angle(self, knee_angle):
        """Angle AFE between crank and coupler (rad), the paper's beta2; 0/180 deg = crank toggle."""
        t = np.asarray(knee_angle, dtype=float)
        F = self.point_F(self.crank_angle(t))
        return _angle_between(-F, self.point_E(t) - F)

    def motion_problem(self, knee_range_rad, n: int = 181) -> str | None:
        """Why this geometry cannot drive the knee over ``knee_range_rad`` (low, high), or None.
        Sampled every ~0.5 deg: the loop must close at every angle, the map knee -> module angle
        must be strictly monotonic (the controller inverts it), and the transmission angle must
        stay within MIN_TRANSMISSION_DEG of a dead point (there the module torque for a knee
        torque grows without bound)."""
        lo, hi = (float(x) for x in knee_range_rad)
        if lo < KNEE_DOMAIN[0] or hi > KNEE_DOMAIN[1]:
            return (f"the motion range {np.rad2deg(lo):.1f}..{np.rad2deg(hi):.1f} deg leaves the maps' domain "
                    f"{np.rad2deg(KNEE_DOMAIN[0]):.0f}..{np.rad2deg(KNEE_DOMAIN[1]):.0f} deg")
        for t in np.linspace(hi, lo, n):
            try:
                self.crank_angle(t)
            except ValueError:
                return f"the loop does not close at knee {np.rad2deg(t):.1f} deg"
        grid = np.linspace(hi, lo, n)
        r = self.ratio(grid)
        if not (np.all(r > 0) or np.all(r < 0)) or not np.all(np.isfinite(r)):
            at = grid[int(np.argmax(np.sign(r) != np.sign(r[0])))]
            return f"the module angle turns back at knee {np.rad2deg(at):.1f} deg (the map is not monotonic)"
        mu = np.rad2deg(self.transmission_angle(grid))
        worst = int(np.argmax(np.abs(mu - 90.0)))
        if abs(mu[worst] - 90.0) > 90.0 - MIN_TRANSMISSION_DEG:
            return (f"the transmission angle is {mu[worst]:.0f} deg at knee {np.rad2deg(grid[worst]):.1f} deg, "
                    f"within {MIN_TRANSMISSION_DEG:.0f} deg of a dead point")
        return None

    # ------------------------------------------------------------------ the paper's statics
    def paper_statics_motor_torque(self, knee_angle, knee_torque):
        """Eq. 38-41 as printed: tau_ak = l_AF tau_k / (l_CD cos(beta2 - pi/2) cos(pi - beta3 - beta4)),
        with beta2 = angle AFE, beta3 = angle FEC, beta4 = atan(l_CD / l_DE), taken from the exact
        geometry (which is what the auxiliary gamma/a/b/c construction computes).

        NOT authoritative. It models the calf as turning about the gear centre C, while the calf
        actually turns about the gear contact point (``instant_center``), and its moment arm
        l_CD cos(pi - beta3 - beta4) drops the l_DE part of the lever. It equals virtual work only
        in the single-pivot limit (l_BC -> 0, l_DE -> 0) with crank and coupler perpendicular
        (beta2 = 90 deg, where Eq. 39's sin(beta2) and the correct 1/sin(beta2) coincide); the tests
        check exactly that and measure the difference for the default geometry."""
        t = np.asarray(knee_angle, dtype=float)
        E, C = self.point_E(t), self.point_C(t)
        F = self.point_F(self.crank_angle(t))
        beta2 = self.crank_coupler_angle(t)
        beta3 = _angle_between(F - E, C - E)
        beta4 = np.arctan2(self.l_CD, self.l_DE)
        denom = self.l_CD * np.cos(beta2 - np.pi / 2) * np.cos(np.pi - beta3 - beta4)
        return self.l_AF * np.asarray(knee_torque, dtype=float) / denom

    # ------------------------------------------------------------------ summary
    def endpoints(self, knee_from=0.0, knee_to=np.deg2rad(-68.0)) -> dict:
        """Motor and crank angles (deg) at the ends of a knee range (default: the assist range)."""
        t = np.array([knee_from, knee_to])
        def deg(x):  # rounded to 1e-9 deg so a closure residual does not print as -0.0
            return (np.round(np.rad2deg(x), 9) + 0.0).tolist()

        return {"knee_deg": deg(t), "motor_deg": deg(self.motor_angle(t)),
                "crank_AF_deg": deg(self.crank_angle(t))}


def _cross(u, v):
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _angle_between(u, v):
    return np.arctan2(np.abs(_cross(u, v)), np.sum(u * v, axis=-1))


class KneeLinkageTable:
    """The maps of a KneeLinkage as dense tables for control loops: linear interpolation over ``n``
    knee angles spanning KNEE_DOMAIN (error ~1e-7 rad at the default n; tested against the closed
    form). Inputs are clipped to the domain. Each map takes a float (UniformTable: a few hundred ns,
    what the bus cycle and the emulator's plant call per joint) or an array (np.interp over the
    same table: the same values)."""

    def __init__(self, linkage: KneeLinkage, n: int = 4001):
        self.linkage = linkage
        self.grid = np.linspace(KNEE_DOMAIN[0], KNEE_DOMAIN[1], n)
        motor = linkage.motor_angle(self.grid)
        if not (np.diff(motor) > 0).all():
            raise ValueError("the knee linkage's motor angle is not monotonic over KNEE_DOMAIN: no inverse table")
        # the inverse on a uniform grid of motor angles, so that it is indexed as the others are
        motor_grid = np.linspace(motor[0], motor[-1], n)
        self._motor = UniformTable(self.grid, motor)
        self._ratio = UniformTable(self.grid, linkage.ratio(self.grid))
        self._knee = UniformTable(motor_grid, np.interp(motor_grid, motor, self.grid))

    def motor_angle(self, knee_angle):
        return self._motor(knee_angle)

    def ratio(self, knee_angle):
        return self._ratio(knee_angle)

    def knee_angle(self, motor_angle):
        return self._knee(motor_angle)

    def motor_torque(self, knee_angle, knee_torque):
        return np.asarray(knee_torque, dtype=float) * self.ratio(knee_angle)

    def motor_speed(self, knee_angle, knee_speed):
        return np.asarray(knee_speed, dtype=float) / self.ratio(knee_angle)


class UniformTable:
    """y(x) by linear interpolation in a table over a uniform grid: x a float, or an array.

    Returns what ``np.interp(x, grid, values)`` returns (the same formula -- slope of the segment
    times the offset from its left end, plus its left value -- and the same clipping to the end
    values outside the grid; tested to 1e-12), but finds the segment by arithmetic on the uniform
    spacing instead of a binary search and costs a few hundred ns instead of numpy's few us per
    scalar call. ``grid`` must be strictly increasing and uniform (np.linspace)."""

    def __init__(self, grid, values):
        x, y = np.asarray(grid, dtype=float), np.asarray(values, dtype=float)
        if x.ndim != 1 or x.shape != y.shape or len(x) < 2:
            raise ValueError(f"UniformTable needs 1-D grid and values of one length >= 2, got {x.shape}, {y.shape}")
        dx = np.diff(x)
        h = (x[-1] - x[0]) / (len(x) - 1)
        if not (dx > 0).all() or np.abs(dx - h).max() > 1e-9 * h:
            raise ValueError("UniformTable needs a strictly increasing, uniform grid")
        self._grid, self._values = x, y
        self._x, self._y = x.tolist(), y.tolist()
        self._slope = (np.diff(y) / dx).tolist()   # np.interp's slope, per segment
        self._x0, self._x1 = self._x[0], self._x[-1]
        self._inv_h = 1.0 / h
        self._last = len(x) - 2                    # index of the last segment

    def __call__(self, x):
        if not isinstance(x, float):   # an array (np.float64 is a float)
            return np.interp(x, self._grid, self._values)
        if x > self._x1:
            return self._y[-1]
        if x < self._x0:
            return self._y[0]
        if x != x:                                 # NaN in, NaN out (as np.interp)
            return x
        xs = self._x
        j = min(int((x - self._x0) * self._inv_h), self._last)
        # the grid is linspace's, not exact multiples of h: move to the segment with xs[j] <= x < xs[j+1]
        if x < xs[j]:
            j -= 1
        elif x >= xs[j + 1] and j < self._last:
            j += 1
        if x == xs[j]:
            return self._y[j]
        if x == xs[j + 1]:
            return self._y[j + 1]
        return self._slope[j] * (x - xs[j]) + self._y[j]
