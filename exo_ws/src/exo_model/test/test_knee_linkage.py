"""Knee linkage: the paper's end points, loop closure, and maps checked by independent means
(finite differences, power balance, velocities of calf points)."""
import numpy as np
import pytest
from scipy.optimize import brentq

from exo_model.knee_linkage import KneeLinkage, KneeLinkageTable

DEG = np.pi / 180
MOTION = np.linspace(0.0, -90.0, 181) * DEG


@pytest.fixture(scope="module")
def lk():
    return KneeLinkage.default()


def test_reproduces_the_papers_end_points(lk):
    ends = np.array([0.0, -68.0]) * DEG
    assert np.rad2deg(lk.motor_angle(ends)) == pytest.approx([0.0, -45.0], abs=1.0)
    assert np.rad2deg(lk.crank_angle(ends)) == pytest.approx([-38.0, -83.0], abs=1.0)


def test_loop_closes_over_the_motion_range(lk):
    E = lk.point_E(MOTION)
    F = lk.point_F(lk.crank_angle(MOTION))
    assert np.hypot(*(E - F).T) == pytest.approx(lk.l_EF, abs=1e-12)
    # gears stay in mesh: B-C distance is constant, and BC turns half the knee angle
    C = lk.point_C(MOTION)
    assert np.hypot(*(C - lk.point_B()).T) == pytest.approx(lk.l_BC, abs=1e-12)


def test_monotonic_without_dead_point(lk):
    motor = lk.motor_angle(MOTION)
    assert np.all(np.diff(motor) < 0)
    r = lk.ratio(MOTION)
    assert np.all(np.isfinite(r)) and r.min() > 0.5 and r.max() < 5
    mu = np.rad2deg(lk.transmission_angle(MOTION))
    b2 = np.rad2deg(lk.crank_coupler_angle(MOTION))
    assert mu.min() > 35 and mu.max() < 145
    assert b2.min() > 35 and b2.max() < 145


def test_fits_the_thigh(lk):
    pts = np.concatenate([lk.point_E(MOTION), lk.point_F(lk.crank_angle(MOTION)), lk.point_C(MOTION)])
    assert np.abs(pts[:, 1]).max() <= 0.06          # within 60 mm of the thigh axis
    assert 0.1 < lk.l_AB < 0.463 - 0.1              # module in the middle part of a 463 mm thigh


def test_ratio_matches_finite_differences(lk):
    h = 1e-6
    fd = 2 * h / (lk.motor_angle(MOTION + h) - lk.motor_angle(MOTION - h))
    assert lk.ratio(MOTION) == pytest.approx(fd, rel=1e-6)


def test_inverse_map_round_trip(lk):
    motor = lk.motor_angle(MOTION)
    assert lk.knee_angle(motor) == pytest.approx(MOTION, abs=1e-10)
    assert lk.knee_angle(motor[7]) == pytest.approx(MOTION[7], abs=1e-10)  # scalar input


def test_table_matches_the_closed_form_for_floats_and_arrays(lk):
    """The control loop's table (floats, per joint) against the closed form, and against its own
    array path (np.interp): off-grid knee angles over the motion range, the inverse at their
    motor angles."""
    table = KneeLinkageTable(lk)
    knee = np.random.default_rng(3).uniform(-90.0 * DEG, 0.0, 500)
    motor = lk.motor_angle(knee)
    for ours, exact, x in ((table.motor_angle, lk.motor_angle, knee), (table.ratio, lk.ratio, knee),
                           (table.knee_angle, lk.knee_angle, motor)):
        per_float = np.array([ours(float(v)) for v in x])
        assert per_float == pytest.approx(exact(x), abs=1e-6)
        assert np.abs(per_float - ours(x)).max() <= 1e-12


def test_torque_map_conserves_power(lk):
    """Virtual work, checked with displacements of the position map, not with ratio()."""
    tau_k = np.linspace(-60, 80, MOTION.size)
    h = 1e-6
    d_motor = lk.motor_angle(MOTION + h) - lk.motor_angle(MOTION - h)
    assert lk.motor_torque(MOTION, tau_k) * d_motor == pytest.approx(tau_k * 2 * h, rel=1e-6)
    assert lk.knee_torque(MOTION, lk.motor_torque(MOTION, tau_k)) == pytest.approx(tau_k)
    w = lk.knee_speed(MOTION, lk.motor_speed(MOTION, 1.3))
    assert w == pytest.approx(1.3)


def test_instant_center_has_zero_velocity(lk):
    """Velocities of two calf points by finite differences: perpendicular to the lines from the ICR."""
    h = 1e-6
    t = MOTION[10:-10:20]
    icr = lk.instant_center(t)
    for point in (lk.point_C, lk.point_E):
        v = (point(t + h) - point(t - h)) / (2 * h)
        r = point(t) - icr
        assert np.sum(v * r, axis=-1) == pytest.approx(0, abs=1e-8)
        # speed = |r| * (calf angular rate relative to the thigh = 1)
        assert np.hypot(*v.T) == pytest.approx(np.hypot(*r.T), rel=1e-6)


def test_unreachable_knee_angle_is_a_clear_error(lk):
    with pytest.raises(ValueError, match="rad"):
        lk.motor_angle(-68.0)  # degrees passed by mistake
    with pytest.raises(ValueError, match="finite"):
        lk.ratio(np.array([0.0, np.nan]))


def test_paper_statics_agrees_with_virtual_work_only_in_its_limit():
    """Eq. 38-41 treat the calf as pivoting at C with lever l_CD: with l_BC, l_DE -> 0 and the crank
    perpendicular to the coupler, it must equal virtual work; for the real geometry it does not."""
    lk = KneeLinkage.from_lengths(0.20, 1e-7, 0.05, 1e-7, 0.05, -38 * DEG)
    t90 = brentq(lambda t: lk.crank_coupler_angle(t) - np.pi / 2, 0.0, -80 * DEG)
    assert lk.paper_statics_motor_torque(t90, 10.0) == pytest.approx(lk.motor_torque(t90, 10.0), rel=1e-4)
    default = KneeLinkage.default()
    rel = np.abs(default.paper_statics_motor_torque(MOTION, 10.0) / default.motor_torque(MOTION, 10.0) - 1)
    assert rel.min() > 0.1  # so the code must not use it as the torque map
