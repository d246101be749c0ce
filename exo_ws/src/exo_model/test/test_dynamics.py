"""Lagrange models against an independent numerical Euler-Lagrange of energies written from the COM
positions (paper Eq. 18), and against energy conservation in a forward simulation."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from exo_model.dynamics import (DoubleSupportChain, DoubleSupportModel, PlanarChain,
                                SingleSupportModel, split_upper_body)

RNG = np.random.default_rng(7)


def com_positions(theta, l, d, a):
    """Eq. 18 written out directly: x = sum a_j l_j sin + d_i sin, y = ... cos."""
    n = len(l)
    pos = np.zeros((n, 2), dtype=np.result_type(theta, float))
    for i in range(n):
        base = sum(a[j] * l[j] * np.array([np.sin(theta[j]), np.cos(theta[j])]) for j in range(i))
        pos[i] = base + d[i] * np.array([np.sin(theta[i]), np.cos(theta[i])])
    return pos


def lagrangian(theta, theta_d, m, l, d, I, a, g=9.81, h=1e-30):
    """L = KE - PE with the COM velocities as directional derivatives of the positions, taken by
    complex-step differentiation (exact to rounding, no model formula involved)."""
    v = com_positions(theta + 1j * h * theta_d, l, d, a).imag / h
    ke = 0.5 * np.sum(m * np.sum(v**2, axis=1)) + 0.5 * np.sum(I * theta_d**2)
    pe = np.sum(m * g * com_positions(theta, l, d, a)[:, 1])
    return ke - pe


def euler_lagrange_q(model, q, qd, qdd, m, l, d, I, a, h=1e-3):
    """tau_i = d/dt dL/dqd_i - dL/dq_i with L written in q (so Eq. 24-26 are checked too)."""
    Xi = np.linalg.inv(model.X)

    def L(qq, qqd):
        return lagrangian(Xi @ (qq - model.Y), Xi @ qqd, m, l, d, I, a)

    n = len(q)
    e = np.eye(n)

    def dL_dqd(qq, qqd):
        return np.array([(L(qq, qqd + h * e[i]) - L(qq, qqd - h * e[i])) / (2 * h) for i in range(n)])

    dt = 1e-4
    ddt = (dL_dqd(q + qd * dt + 0.5 * qdd * dt**2, qd + qdd * dt)
           - dL_dqd(q - qd * dt + 0.5 * qdd * dt**2, qd - qdd * dt)) / (2 * dt)
    hq = 1e-6
    dL_dq = np.array([(L(q + hq * e[i], qd) - L(q - hq * e[i], qd)) / (2 * hq) for i in range(n)])
    return ddt - dL_dq


def random_rods(n):
    m = RNG.uniform(1, 20, n)
    l = RNG.uniform(0.2, 0.5, n)
    d = l * RNG.uniform(0.3, 0.7, n)
    I = m * (0.3 * l) ** 2
    return m, l, d, I


@pytest.mark.parametrize("cls", [SingleSupportModel, DoubleSupportChain])
def test_inverse_dynamics_matches_numerical_euler_lagrange(cls):
    n = cls.X.shape[0]
    m, l, d, I = random_rods(n)
    model = cls(m, l, d, I)
    for _ in range(3):
        q = RNG.uniform(-0.6, 0.6, n)
        qd, qdd = RNG.uniform(-2, 2, n), RNG.uniform(-5, 5, n)
        expected = euler_lagrange_q(model, q, qd, qdd, m, l, d, I, cls.A)
        assert model.inverse_dynamics(q, qd, qdd) == pytest.approx(expected, rel=1e-6, abs=1e-6)


def test_paper_model_from_parameters_matches_numerical_euler_lagrange():
    model = SingleSupportModel.from_parameters()
    c = model.chain
    q = np.array([0.1, -0.2, 0.15, 0.3, -0.5, 0.05])
    qd, qdd = np.array([1.0, -2, 0.5, 2, -3, 1]), np.array([-3.0, 4, 2, -6, 8, 1])
    expected = euler_lagrange_q(model, q, qd, qdd, c.m, c.l, c.d, c.inertia, model.A)
    assert model.inverse_dynamics(q, qd, qdd) == pytest.approx(expected, rel=1e-6, abs=1e-6)


def test_gravity_sign_of_a_horizontal_pendulum():
    """A rod pinned at its end, held horizontal forward (theta = pi/2): gravity pulls it down, so
    the pin must apply -m g d (a torque towards smaller theta)."""
    ch = PlanarChain([2.0], [1.0], [0.5], [0.1], [1.0])
    T = ch.generalized_forces(np.array([np.pi / 2]), np.zeros(1), np.zeros(1))
    assert T == pytest.approx([-2.0 * 9.81 * 0.5])


def test_free_motion_conserves_energy():
    m, l, d, I = random_rods(6)
    model = SingleSupportModel(m, l, d, I)
    ch = model.chain

    def rhs(_, s):
        th, thd = s[:6], s[6:]
        rhs_ = -ch.generalized_forces(th, thd, np.zeros(6))  # = -(C thd + g)
        return np.r_[thd, np.linalg.solve(ch.mass_matrix(th), rhs_)]

    s0 = np.r_[RNG.uniform(-0.5, 0.5, 6) + [0, 0, 0, np.pi, np.pi, np.pi / 2], RNG.uniform(-1, 1, 6)]
    sol = solve_ivp(rhs, (0, 1.0), s0, rtol=1e-10, atol=1e-10, dense_output=True)

    def energy(s):  # independent of the model: from the positions
        th, thd = s[:6], s[6:]
        return lagrangian(th, thd, m, l, d, I, model.A) + 2 * np.sum(
            m * 9.81 * com_positions(th, l, d, model.A)[:, 1])

    e = [energy(sol.sol(t)) for t in np.linspace(0, 1, 11)]
    assert np.ptp(e) < 1e-5 * max(1.0, abs(e[0]))


def test_vectorised_shapes_and_bad_input():
    model = SingleSupportModel.from_parameters()
    q = RNG.uniform(-0.5, 0.5, (50, 6))
    qd, qdd = RNG.uniform(-1, 1, (50, 6)), RNG.uniform(-1, 1, (50, 6))
    tau = model.inverse_dynamics(q, qd, qdd)
    assert tau.shape == (50, 6)
    assert tau[17] == pytest.approx(model.inverse_dynamics(q[17], qd[17], qdd[17]))
    H = model.mass_matrix(model.theta_from_q(q))
    assert H.shape == (50, 6, 6)
    assert np.all(np.linalg.eigvalsh(H) > 0)
    with pytest.raises(ValueError, match="same shape"):
        model.inverse_dynamics(q[:, :5], qd[:, :5], qdd[:, :5])


def test_matrix_form_equals_the_fast_form():
    """H thdd + C thd + g (Eq. 22 with the matrices of Eq. 23) against generalized_forces."""
    model = SingleSupportModel.from_parameters()
    th = RNG.uniform(-1, 1, 6)
    thd, thdd = RNG.uniform(-2, 2, 6), RNG.uniform(-2, 2, 6)
    T = model.mass_matrix(th) @ thdd + model.coriolis(th, thd) @ thd + model.gravity(th)
    assert model.chain.generalized_forces(th, thd, thdd) == pytest.approx(T)


def test_upper_body_split_is_the_lever_rule():
    mq, mh = split_upper_body(60.0, 0.1, 0.3)  # COM 0.1 m behind the front ankle, 0.3 from the hind
    assert (mq, mh) == pytest.approx((45.0, 15.0))
    assert split_upper_body(60.0, 0.5, -0.1)[0] == pytest.approx(60 * 0.1 / 0.6)


def test_double_support_static_load_balances_the_upper_body():
    """Standing still on both feet: the two ankle torques hold the upper body's weight moment, and
    each leg carries the share Eq. 27 gives."""
    ds = DoubleSupportModel()
    qf = np.array([-0.25, -0.05, 0.3])   # front leg: shank leans back
    qh = np.array([0.25, -0.05, -0.2])   # hind leg: shank leans forward
    front, hind = ds.torso_shares(qf, qh)
    assert front + hind == pytest.approx(1.0)
    xq, xh = -ds.torso_com_x(qf), ds.torso_com_x(qh)
    assert front * xq == pytest.approx(hind * xh)
    z = np.zeros(3)
    tf, th = ds.inverse_dynamics(qf, z, z, qh, z, z)
    m3 = ds.full.chain.m[2] * 9.81
    legs_f = ds.bare.inverse_dynamics(qf, z, z)
    legs_h = ds.bare.inverse_dynamics(qh, z, z)
    # ankle torque from the torso = -(share m3 g) * horizontal lever of the torso COM
    assert tf[0] - legs_f[0] == pytest.approx(front * m3 * xq, rel=1e-9)
    assert th[0] - legs_h[0] == pytest.approx(-hind * m3 * xh, rel=1e-9)


def test_suspended_leg_holding_torques():
    """Leg held horizontal forward (hip 90 deg, knee straight): the hip carries the whole leg's
    weight moment as a flexion (+) torque, the knee the lower leg's as an extension (+) torque."""
    from exo_model.dynamics import SuspendedLeg

    leg = SuspendedLeg()
    (m1, m2), (l1, _), (d1, d2) = leg.chain.m, leg.chain.l, leg.chain.d
    tau = leg.inverse_dynamics(np.array([np.pi / 2, 0.0]), np.zeros(2), np.zeros(2))
    assert tau == pytest.approx([9.81 * (m1 * d1 + m2 * (l1 + d2)), 9.81 * m2 * d2])
    # hanging straight down is an equilibrium
    assert leg.inverse_dynamics(np.zeros(2), np.zeros(2), np.zeros(2)) == pytest.approx([0, 0], abs=1e-12)
