"""The emulator's plant in plain floats against numpy references: the linkage table lookup against
np.interp, and a trajectory against one integrated with exo_model's PlanarChain matrices."""
import math

import numpy as np
import pytest

from exo_model.knee_linkage import UniformTable
from exo_module_sim.plant import LegPlant, ModuleDrive
from exo_model.knee_linkage import KNEE_DOMAIN


def test_uniform_table_returns_np_interp():
    pl = LegPlant(ModuleDrive(), ModuleDrive())
    grid = pl.table.grid
    rng = np.random.default_rng(1)
    h = grid[1] - grid[0]
    xs = np.concatenate([
        rng.uniform(KNEE_DOMAIN[0] - 0.2, KNEE_DOMAIN[1] + 0.2, 20000),   # inside and beyond both ends
        grid, grid + 1e-15, grid - 1e-15, grid + 0.5 * h,                 # on and next to grid points
        [KNEE_DOMAIN[0], KNEE_DOMAIN[1], -np.inf, np.inf]])
    for table, ours in ((pl.table.motor_angle, pl._motor_angle), (pl.table.ratio, pl._ratio)):
        want = table(xs)
        got = np.array([ours(float(x)) for x in xs])
        assert np.abs(got - want).max() <= 1e-12
    assert math.isnan(pl._ratio(math.nan))


def test_uniform_table_refuses_a_grid_it_cannot_index():
    with pytest.raises(ValueError, match="uniform"):
        UniformTable([0.0, 1.0, 3.0], [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="length"):
        UniformTable([0.0, 1.0], [0.0])


class MatrixLeg:
    """The reference: the same leg integrated the way it was before the plant went to plain floats,
    with numpy arrays, the mass matrix and bias from exo_model's PlanarChain (not the plant's
    scalar expansion of them) and the linkage ratio from np.interp (KneeLinkageTable)."""

    J = np.array([[-1.0, 0.0], [-1.0, -1.0]])   # theta_d = J qd, theta = (pi - hip, pi - hip - knee)

    def __init__(self, pl: LegPlant):
        self.pl = pl
        self.q, self.qd, self.torque = np.zeros(2), np.zeros(2), np.zeros(2)

    def accel(self, q, qd, tau):
        pl, J = self.pl, self.J
        theta = np.array([np.pi - q[0], np.pi - q[0] - q[1]])
        ratio = float(pl.table.ratio(q[1]))
        M = J.T @ pl.chain.mass_matrix(theta) @ J + np.diag([pl.hip.reflected_inertia,
                                                             pl.knee.reflected_inertia / ratio**2])
        bias = J.T @ pl.chain.generalized_forces(theta, J @ qd, np.zeros(2))
        alpha_d = qd[1] / ratio
        fric = np.array([pl.hip.viscous * qd[0] + pl.hip.coulomb * np.tanh(qd[0] / 0.01),
                         pl.knee.viscous * alpha_d + pl.knee.coulomb * np.tanh(alpha_d / 0.01)])
        stop = np.zeros(2)
        for i, (lo, hi) in enumerate((pl.hip_range, pl.knee_range)):
            if q[i] < lo:
                stop[i] = pl.STOP_K * (lo - q[i]) - pl.STOP_D * min(qd[i], 0.0)
            elif q[i] > hi:
                stop[i] = pl.STOP_K * (hi - q[i]) - pl.STOP_D * max(qd[i], 0.0)
        rhs = np.array([tau[0] - fric[0], (tau[1] - fric[1]) / ratio]) + stop - bias
        return np.linalg.solve(M, rhs)

    def step(self, dt, hip_cmd, knee_cmd, substep=0.001):
        pl = self.pl
        cmd = np.array([np.clip(hip_cmd, -pl.hip.max_torque_Nm, pl.hip.max_torque_Nm),
                        np.clip(knee_cmd, -pl.knee.max_torque_Nm, pl.knee.max_torque_Nm)])
        lag = np.array([pl.hip.torque_lag_s, pl.knee.torque_lag_s])
        n = max(1, int(np.ceil(dt / substep)))
        h = dt / n
        for _ in range(n):
            self.torque += (cmd - self.torque) * (1.0 - np.exp(-h / lag))
            self.qd += h * self.accel(self.q, self.qd, self.torque)
            self.q += h * self.qd


def _random_torque_steps(seconds, seed=7):
    """Module torque commands (N m) at 500 Hz, a new random pair every 0.1 s, large enough to
    drive the hip and the knee into their hard stops."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-60.0, 60.0, (int(seconds * 10), 2)).repeat(50, axis=0)


def _deviation(pl, ref):
    """Largest difference of the states, scaled to ~rad: q (rad), qd / 10 (rad/s), torque / 100 (N m)."""
    return max(np.abs(np.subtract(pl.q, ref.q)).max(), np.abs(np.subtract(pl.qd, ref.qd)).max() / 10,
               np.abs(np.subtract(pl.torque, ref.torque)).max() / 100)


def _in_range(pl):
    return pl.hip_range[0] <= pl.q[0] <= pl.hip_range[1] and pl.knee_range[0] <= pl.q[1] <= pl.knee_range[1]


def _run_both(seconds, restart_each_step):
    """The plant and the reference under the same input; ``restart_each_step``: the reference
    starts each step from the plant's state. Returns the largest deviation, the number of steps
    that ended beyond a hard stop, and both legs."""
    pl = LegPlant(ModuleDrive(), ModuleDrive())
    ref = MatrixLeg(LegPlant(ModuleDrive(), ModuleDrive()))
    worst, stops = 0.0, 0
    for hip_cmd, knee_cmd in _random_torque_steps(seconds):
        if restart_each_step:
            ref.q, ref.qd, ref.torque = np.array(pl.q), np.array(pl.qd), np.array(pl.torque)
        pl.step(0.002, hip_cmd, knee_cmd)
        ref.step(0.002, hip_cmd, knee_cmd)
        worst = max(worst, _deviation(pl, ref))
        stops += not _in_range(pl)
    return worst, stops, pl, ref


def test_plant_steps_as_the_matrix_reference():
    """Each 2 ms step from the plant's own state, 4 s of random torque input through the hard stops:
    the step error is rounding only. (Over a whole trajectory the leg, a double pendulum with
    stops, amplifies rounding differences ~e-fold per 0.1 s: see the next test.)"""
    worst, stops, _, _ = _run_both(4.0, restart_each_step=True)
    assert stops > 50, "the input did not exercise the hard stops"
    assert worst < 1e-12


def test_plant_trajectory_equals_the_matrix_reference():
    """1.6 s of the same input integrated separately by both, the cached module-side views too."""
    worst, stops, pl, ref = _run_both(1.6, restart_each_step=False)
    assert stops > 20, "the input did not exercise the hard stops"
    assert worst < 1e-9
    assert pl.module_angles() == pytest.approx((ref.q[0], float(pl.table.motor_angle(ref.q[1]))), abs=1e-9)
    assert pl.module_speeds() == pytest.approx((ref.qd[0], ref.qd[1] / float(pl.table.ratio(ref.q[1]))), abs=1e-8)


def test_plant_matches_the_generic_chain_dynamics():
    """The plant's scalar two-rod dynamics against exo_model's PlanarChain in matrix form."""
    pl = LegPlant(ModuleDrive(), ModuleDrive())
    ch = pl.chain
    J = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    for q, qd, tau in (((0.3, -0.6), (1.0, -2.0), (5.0, -3.0)), ((-0.2, -1.2), (-0.5, 0.7), (0.0, 10.0))):
        q, qd = np.array(q), np.array(qd)
        theta = np.array([np.pi - q[0], np.pi - q[0] - q[1]])
        ratio = float(pl.linkage.ratio(q[1]))
        M = J.T @ ch.mass_matrix(theta) @ J + np.diag([pl.hip.reflected_inertia, pl.knee.reflected_inertia / ratio**2])
        bias = J.T @ ch.generalized_forces(theta, J @ qd, np.zeros(2))
        alpha_d = qd[1] / ratio
        fric = [pl.hip.viscous * qd[0] + pl.hip.coulomb * np.tanh(qd[0] / 0.01),
                pl.knee.viscous * alpha_d + pl.knee.coulomb * np.tanh(alpha_d / 0.01)]
        rhs = np.array([tau[0] - fric[0], (tau[1] - fric[1]) / ratio]) - bias
        assert pl.accel(q, qd, tau) == pytest.approx(np.linalg.solve(M, rhs), rel=1e-4)


def test_plant_hangs_still_and_stops_at_the_knee_limit():
    pl = LegPlant(ModuleDrive(), ModuleDrive(max_torque_Nm=150))
    for _ in range(200):
        pl.step(0.002, 0.0, 0.0)
    assert np.abs(pl.q).max() < 1e-9              # hanging straight down is an equilibrium
    for _ in range(1500):
        pl.step(0.002, 0.0, -60.0)                # drive the knee into flexion
    assert -np.deg2rad(92) < pl.q[1] < -np.deg2rad(88)   # held by the -90 deg hard stop
