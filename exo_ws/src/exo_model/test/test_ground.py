"""The ground model (Lagrange, floating base, GRF at the CoP) against an independent Newton-Euler
bottom-up recursion written here with vectors in the usual counter-clockwise sense, its J_c^T F
term against virtual work on an explicitly written contact point, and its loads."""
import numpy as np
import pytest

from exo_model import params
from exo_model.gait import GaitReference
from exo_model.ground import GroundModel, human_only
from exo_model.ground_feed_forward import GroundFeedForward, derive_cop
from exo_model.ground_loads import MeasuredLoads
from exo_model.segments import leg_and_torso_segments

RNG = np.random.default_rng(14)
GRAV = np.array([0.0, -9.81])


def cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def perp(r):
    return np.array([-r[1], r[0]])


def newton_euler_leg(seg, q, qd, qdd, a_hip, F, rho):
    """Bottom-up recursion for one leg, hip at the origin. Angles ccw from +x: thigh
    phi - pi/2, shank phi + knee - pi/2, foot phi + knee + ankle (it points forward at 0).
    Returns the ccw moments (hip, knee, ankle) the proximal body applies to the distal one, the
    hip force on the thigh, and the COM accelerations and masses (for the whole-body checks)."""
    ang = [q[0] - np.pi / 2, q[0] + q[1] - np.pi / 2, q[0] + q[1] + q[2]]
    om = [qd[0], qd[0] + qd[1], qd[0] + qd[1] + qd[2]]
    al = [qdd[0], qdd[0] + qdd[1], qdd[0] + qdd[1] + qdd[2]]
    u = [np.array([np.cos(a), np.sin(a)]) for a in ang]
    bodies = [seg["thigh"], seg["shank"], seg["foot"]]
    # joint positions and accelerations going down: hip, knee, ankle
    p, a = [np.zeros(2)], [np.asarray(a_hip, float)]
    for i in range(2):
        r = bodies[i].length * u[i]
        p.append(p[i] + r)
        a.append(a[i] + al[i] * perp(r) - om[i] ** 2 * r)
    c, ac = [], []
    for i in range(3):
        r = bodies[i].com * u[i]
        c.append(p[i] + r)
        ac.append(a[i] + al[i] * perp(r) - om[i] ** 2 * r)
    cop = p[2] + np.asarray(rho, float)
    # foot, then shank, then thigh: R = force, M = ccw moment from the proximal body
    R_d, M_d, ext_point, ext_F = None, None, cop, np.asarray(F, float)
    moments, R = [], None
    for i in (2, 1, 0):
        m, I = bodies[i].mass, bodies[i].inertia
        R = m * ac[i] - m * GRAV - (ext_F if R_d is None else -R_d)
        M = I * al[i] - cross(p[i] - c[i], R)
        if R_d is None:
            M -= cross(ext_point - c[i], ext_F)
        else:
            M += M_d + cross(p[i + 1] - c[i], R_d)
        moments.insert(0, M)
        R_d, M_d = R, M
    return np.array(moments), R, ac, [b.mass for b in bodies]


def random_state(n_legs=2):
    q = np.stack([RNG.uniform(-0.5, 0.5, n_legs), RNG.uniform(-1.0, 0.0, n_legs),
                  RNG.uniform(-0.3, 0.3, n_legs)], -1)
    qd, qdd = RNG.uniform(-3, 3, (n_legs, 3)), RNG.uniform(-20, 20, (n_legs, 3))
    torso = (RNG.uniform(-0.2, 0.2), RNG.uniform(-1, 1), RNG.uniform(-5, 5))
    F = np.stack([RNG.uniform(-200, 200, n_legs), RNG.uniform(0, 900, n_legs)], -1)
    rho = np.stack([RNG.uniform(-0.05, 0.2, n_legs), np.full(n_legs, -0.066)], -1)
    return q, qd, qdd, torso, F, rho


@pytest.mark.parametrize("exo", [True, False])
def test_lagrange_ground_model_equals_newton_euler_bottom_up(exo):
    p = params.load()
    model = GroundModel(p, exo=exo)
    seg = leg_and_torso_segments(p if exo else human_only(p))
    for _ in range(5):
        q, qd, qdd, torso, F, rho = random_state()
        a_hip = RNG.uniform(-3, 3, 2)
        res = model.inverse_dynamics(q, qd, qdd, torso, F, rho, base_acc=a_hip)
        for leg in range(2):
            M, *_ = newton_euler_leg(seg, q[leg], qd[leg], qdd[leg], a_hip, F[leg], rho[leg])
            scale = max(1.0, np.abs(M).max())
            assert res.tau[leg] == pytest.approx(M, abs=1e-9 * scale)


def test_base_rows_are_newtons_law_and_the_torso_row_its_moment_balance():
    """With the base acceleration solved, the NE accelerations of every body satisfy
    sum m a = sum F + M g; the torso residual is the torso's moment balance about the hip."""
    p = params.load()
    model = GroundModel(p)
    seg = leg_and_torso_segments(p)
    for _ in range(5):
        q, qd, qdd, torso, F, rho = random_state()
        res = model.inverse_dynamics(q, qd, qdd, torso, F, rho)
        momentum_rate, hip_moments = np.zeros(2), 0.0
        for leg in range(2):
            M, _, ac, masses = newton_euler_leg(seg, q[leg], qd[leg], qdd[leg], res.base_acc, F[leg], rho[leg])
            momentum_rate += sum(m * a for m, a in zip(masses, ac))
            hip_moments += M[0]
        t = seg["torso"]
        th, thd, thdd = torso                       # cw from the vertical; ccw angle = pi/2 - th
        u = np.array([np.sin(th), np.cos(th)])
        a_t = res.base_acc + (-thdd) * perp(t.com * u) - thd**2 * t.com * u
        momentum_rate += t.mass * a_t
        assert momentum_rate == pytest.approx(F.sum(0) + model.mass * GRAV, abs=1e-9 * 1e3)
        # ccw moment the torso lacks about the hip; the model's residual is its cw counterpart
        lack = t.inertia * (-thdd) + cross(t.com * u, t.mass * (a_t - GRAV)) + hip_moments
        assert res.torso_residual == pytest.approx(-lack, abs=1e-9 * 1e2)


def contact_point(seg, q, rho_body):
    """CoP as a point fixed in the foot, hip at the origin; rho_body = (along, normal) in the foot's
    own axes. Written with the anatomical angles directly (shank forward angle phi + knee)."""
    phi, knee, ankle = q
    knee_p = seg["thigh"].length * np.array([np.sin(phi), -np.cos(phi)])
    b = phi + knee
    ankle_p = knee_p + seg["shank"].length * np.array([np.sin(b), -np.cos(b)])
    e = np.array([np.cos(b + ankle), np.sin(b + ankle)])
    n = np.array([-np.sin(b + ankle), np.cos(b + ankle)])
    return ankle_p + rho_body[0] * e + rho_body[1] * n


def test_contact_term_is_the_virtual_work_of_the_force():
    """tau(F) - tau(0) = -J_c^T F with J_c = d r_c / d q by complex step on the contact point."""
    p = params.load()
    model, seg = GroundModel(p), leg_and_torso_segments(p)
    for _ in range(5):
        q, qd, qdd, torso, F, rho = random_state()
        a = RNG.uniform(-2, 2, 2)
        with_f = model.inverse_dynamics(q, qd, qdd, torso, F, rho, base_acc=a).tau
        without = model.inverse_dynamics(q, qd, qdd, torso, 0 * F, rho, base_acc=a).tau
        for leg in range(2):
            b = q[leg, 0] + q[leg, 1] + q[leg, 2]
            e, n = np.array([np.cos(b), np.sin(b)]), np.array([-np.sin(b), np.cos(b)])
            rho_body = np.array([rho[leg] @ e, rho[leg] @ n])
            h = 1e-20
            J = np.array([contact_point(seg, q[leg] + 1j * h * np.eye(3)[i], rho_body).imag / h
                          for i in range(3)])          # rows: d r_c / d q_i
            assert contact_point(seg, q[leg], rho_body) == pytest.approx(
                model.ankle_position(q)[leg] + rho[leg], abs=1e-12)
            assert with_f[leg] - without[leg] == pytest.approx(-J @ F[leg], abs=1e-9)


def test_cop_reproduces_the_published_ankle_moment_and_rolls_heel_to_toe():
    p = params.load()
    loads, bare = MeasuredLoads(p), GroundModel(p, exo=False)
    cop = derive_cop(p, loads, bare)
    foot_length = 0.152 * p["subject"]["height_m"]       # Winter Fig. 4.1, heel to toe
    thr = p["ground_model"]["cop_min_grf_N_per_kg"]
    for leg in ("left", "right"):
        fy = loads.raw_grf(leg)[:, 1]
        stance = np.flatnonzero(fy > thr)
        rho = cop[leg][stance]
        assert np.ptp(cop[leg]) < foot_length
        assert rho[-1] - rho[0] > 0.1                       # rolls forward by > 10 cm over stance
        assert np.all(rho > -0.08) and np.all(rho < foot_length)
    # the inversion: with the raw forces at this CoP the bare subject's ankle torque is the published
    ff = GroundFeedForward(p, exo=False)
    ref = GaitReference.from_parameters(p, speed=p["gait"]["source_speed_m_s"])
    T, n = ref.stride_time, loads.samples
    ph = np.arange(n) / n
    pos, vel, acc = (a.reshape(-1, 2, 3) for a in ref.evaluate(ph * T, clip=False))
    th, d1, d2 = loads.torso_phase(ph)
    F = np.stack([loads.raw_grf(leg)[np.round(loads.leg_phase(leg, ph) * n).astype(int) % n]
                  for leg in ("left", "right")], -2) * ff.model.mass
    rho = np.zeros_like(F)
    rho[..., 1] = -ff.model.ankle_height
    for i, leg in enumerate(("left", "right")):
        rho[:, i, 0] = cop[leg][np.round(loads.leg_phase(leg, ph) * n).astype(int) % n]
    tau = ff.model.inverse_dynamics(pos, vel, acc, (th, d1 / T, d2 / T**2), F, rho).tau
    for i, leg in enumerate(("left", "right")):
        on = F[:, i, 1] > thr * ff.model.mass
        pub = loads.published_moment(leg, "ankle", ph) * ff.model.mass
        assert tau[on, i, 2] == pytest.approx(pub[on], abs=1e-9)


def test_loads_stand_at_blend_zero_and_scale_with_the_stride_time():
    ff = GroundFeedForward()
    M, g = ff.model.mass, ff.model.g
    F, rho = ff.loads_at(0.3, ff.loads.source_stride_time, blend=0.0)
    assert F == pytest.approx(np.array([[0, M * g / 2]] * 2))
    assert rho[:, 0] == pytest.approx(ff.stand_cop)
    ph = np.linspace(0, 1, 50, endpoint=False)
    F0 = ff.loads_at(ph, ff.loads.source_stride_time)[0]
    assert F0 == pytest.approx(np.stack([ff.loads.grf_per_kg(l, ph) for l in ("left", "right")], -2) * M)
    T = 1.3 * ff.loads.source_stride_time                # slower: accelerations / 1.69
    F1 = ff.loads_at(ph, T)[0]
    k = 1 / 1.3**2
    assert F1.sum(-2) - M * np.array([0, g]) == pytest.approx(k * (F0.sum(-2) - M * np.array([0, g])), abs=1e-9)
    assert np.all(ff.loads_at(ph, T)[0][..., 1] >= 0)


def test_forces_are_zero_in_mid_swing_and_never_negative():
    loads = MeasuredLoads()
    ph = np.linspace(0, 1, 2001)
    for leg in ("left", "right"):
        f = loads.grf_per_kg(leg, ph)
        assert f[:, 1].min() >= -1e-12
        mid_swing = np.abs(loads.leg_phase(leg, ph) - 0.82) < 0.05
        assert np.abs(f[mid_swing]).max() < 1e-9


def test_left_cycle_offset_from_the_pelvis_tilt_is_half_a_cycle():
    assert MeasuredLoads().left_offset_from_pelvis_tilt() == pytest.approx(0.5, abs=0.01)
