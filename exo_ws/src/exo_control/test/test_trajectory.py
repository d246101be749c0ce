"""Trajectory chunks (exo_control.trajectory) against scipy's Bernstein-basis Hermite interpolation
(scipy.interpolate.BPoly.from_derivatives), plus the message checks and staleness."""
import math
from types import SimpleNamespace as NS

import numpy as np
import pytest
from scipy.interpolate import BPoly

from exo_common import contract
from exo_control.trajectory import Chunk, NonFiniteReference, chunk_from_msg

JOINTS = contract.JOINTS
START = 1.7e9 + 0.123   # s since the epoch, as a header stamp would be


def random_chunk(rng, n=6, order=3, start=START):
    """(Chunk, t, position, velocity, acceleration, effort): a chunk with uneven point spacing and
    ``order`` = 3 (pos, vel, acc), 2 (pos, vel) or 1 (pos) given."""
    t = np.cumsum(rng.uniform(0.004, 0.02, n)) - 0.003
    pos, vel, acc, eff = (rng.normal(scale=s, size=(n, 4)) for s in (0.5, 2.0, 30.0, 20.0))
    c = Chunk(JOINTS, start, t, pos, vel if order > 1 else None, acc if order > 2 else None, eff)
    return c, t, pos, vel, acc, eff


def reference(t, pos, vel, acc, order):
    """scipy's piecewise polynomial matching ``order`` derivatives at each knot (quintic/cubic)."""
    y = np.stack([pos, vel, acc][:order], axis=1)     # (n, order, J)
    return BPoly.from_derivatives(t, y)


@pytest.mark.parametrize("order", [3, 2])
def test_hermite_pieces_match_scipy_values_and_derivatives(order):
    rng = np.random.default_rng(order)
    for _ in range(5):
        c, t, pos, vel, acc, eff = random_chunk(rng, order=order)
        bp = reference(t, pos, vel, acc, order)
        out = c.buffer()
        for w in rng.uniform(t[0], t[-1], 200):
            when = START + w
            rel = when - START     # the time the chunk evaluates at (float rounding of the epoch)
            p, v, a, e = c.sample(when, out)
            # scales: pos ~0.5 rad, vel ~2 rad/s, acc ~30 rad/s^2; pieces 4-20 ms long with random
            # (non-smooth) data, so the polynomial's jerk is large -- tolerances relative to that
            assert p == pytest.approx(bp(rel), abs=1e-9)
            assert v == pytest.approx(bp(rel, 1), abs=1e-6)
            assert a == pytest.approx(bp(rel, 2), abs=1e-3)
            i = np.searchsorted(t, rel) - 1
            u = (rel - t[i]) / (t[i + 1] - t[i])
            assert e == pytest.approx((1 - u) * eff[i] + u * eff[i + 1], abs=1e-9)


def test_linear_when_only_positions():
    rng = np.random.default_rng(7)
    c, t, pos, *_ = random_chunk(rng, order=1)
    for w in rng.uniform(t[0], t[-1], 100):
        p, v, a, _ = c.sample(START + w)
        rel = (START + w) - START
        assert p == pytest.approx([np.interp(rel, t, pos[:, j]) for j in range(4)], abs=1e-9)
        i = np.searchsorted(t, rel) - 1
        assert v == pytest.approx((pos[i + 1] - pos[i]) / (t[i + 1] - t[i]), rel=1e-9)
        assert np.all(a == 0)


@pytest.mark.parametrize("order", [3, 2, 1])
def test_knots_are_hit_and_continuous(order):
    rng = np.random.default_rng(10 + order)
    # start 0: times resolved to 1e-18 s (at the epoch's 1.7e9 s a float resolves 2.4e-7 s, more
    # than the 1e-10 s either side of a knot looked at here)
    c, t, pos, vel, acc, eff = random_chunk(rng, order=order, start=0.0)
    eps = 1e-10   # the values move by up to ~1e-5 (effort: 2.5e4 N m/s) over it
    for k in range(1, len(t) - 1):
        left, right = c.sample(t[k] - eps), c.sample(t[k] + eps)
        assert left[0] == pytest.approx(pos[k], abs=1e-6) and right[0] == pytest.approx(pos[k], abs=1e-6)
        assert left[3] == pytest.approx(eff[k], abs=1e-5) and right[3] == pytest.approx(eff[k], abs=1e-5)
        if order > 1:   # velocity continuous (and equal to the given one) from cubic on
            assert left[1] == pytest.approx(vel[k], abs=1e-4) and right[1] == pytest.approx(vel[k], abs=1e-4)
        if order > 2:   # acceleration too for the quintic
            assert left[2] == pytest.approx(acc[k], abs=0.05) and right[2] == pytest.approx(acc[k], abs=0.05)
    # the chunk's own last point is reached exactly at its end
    p, v, a, e = c.sample(c.end)
    assert p == pytest.approx(pos[-1], abs=1e-6) and e == pytest.approx(eff[-1], abs=1e-6)


def test_before_the_first_point_gives_its_values_and_after_the_end_none():
    rng = np.random.default_rng(3)
    c, t, pos, vel, acc, eff = random_chunk(rng)
    for when in (START - 5.0, START + t[0] - 1e-3, START + t[0]):
        p, v, a, e = c.sample(when)
        assert np.array_equal(p, pos[0]) and np.array_equal(v, vel[0])
        assert np.array_equal(a, acc[0]) and np.array_equal(e, eff[0])
    assert c.end == START + t[-1]
    assert c.sample(c.end) is not None
    assert c.sample(c.end + 1e-6) is None
    assert c.sample(float("nan")) is None


def test_single_point_holds_until_hold_s_then_is_stale():
    p0, v0 = np.array([0.1, -0.2, 0.3, -0.4]), np.array([1.0, 2.0, 3.0, 4.0])
    c = Chunk(JOINTS, START, [0.02], [p0], [v0], None, [[5.0, 6.0, 7.0, 8.0]], hold_s=0.1)
    assert c.end == START + 0.02 + 0.1
    for when in (START, START + 0.05, c.end):
        p, v, a, e = c.sample(when)
        assert np.array_equal(p, p0) and np.array_equal(v, v0) and np.all(a == 0)
        assert np.array_equal(e, [5.0, 6.0, 7.0, 8.0])
    assert c.sample(c.end + 1e-6) is None
    # with several points hold_s plays no part
    c2 = Chunk(JOINTS, START, [0.0, 0.01], [p0, p0], hold_s=0.1)
    assert c2.end == START + 0.01


def test_out_buffer_is_filled_in_place_and_chunk_is_immutable():
    rng = np.random.default_rng(4)
    c, t, *_ = random_chunk(rng)
    out = c.buffer()
    rows = c.sample(START + 0.5 * (t[1] + t[2]), out)
    assert all(np.shares_memory(r, out) for r in rows)
    assert np.array_equal(out, np.array(rows))
    with pytest.raises(ValueError):
        c.position[0, 0] = 1.0
    with pytest.raises(AttributeError):
        c.start = 0.0


# ------------------------------------------------------------------ messages

def stamp(s):
    sec = math.floor(s)
    return NS(sec=sec, nanosec=int(round((s - sec) * 1e9)))


def point(pos, vel=(), acc=(), eff=(), tfs=0.0):
    return NS(positions=list(pos), velocities=list(vel), accelerations=list(acc), effort=list(eff),
              time_from_start=stamp(tfs))


def msg(points, names=JOINTS, start=START):
    return NS(header=NS(stamp=stamp(start)), joint_names=list(names), points=points)


def good_points(n=3):
    rng = np.random.default_rng(5)
    return [point(rng.normal(size=4), rng.normal(size=4), rng.normal(size=4), rng.normal(size=4), 0.01 * i)
            for i in range(n)]


def test_message_converts_and_joints_are_mapped_by_name():
    pts = good_points()
    c = chunk_from_msg(msg(pts), JOINTS, 0.1, now=0.0)
    assert c.joints == JOINTS and c.t.tolist() == pytest.approx([0.0, 0.01, 0.02], abs=1e-9)
    assert c.start == pytest.approx(START, abs=1e-6)
    assert np.array_equal(c.position, [p.positions for p in pts])
    assert np.array_equal(c.acceleration, [p.accelerations for p in pts])
    # the same trajectory with its joints listed in another order gives the same chunk
    perm = [2, 0, 3, 1]
    shuffled = [point(*(np.array(getattr(p, f))[perm] for f in ("positions", "velocities", "accelerations",
                                                                 "effort")), tfs=0.01 * i)
                for i, p in enumerate(pts)]
    c2 = chunk_from_msg(msg(shuffled, names=[JOINTS[i] for i in perm]), JOINTS, 0.1, now=0.0)
    for f in ("position", "velocity", "acceleration", "effort"):
        assert np.array_equal(getattr(c2, f), getattr(c, f))


def test_stamp_zero_means_now_and_absent_fields():
    m = msg([point([0.1, 0.2, 0.3, 0.4])], start=0.0)
    c = chunk_from_msg(m, JOINTS, 0.1, now=START)
    assert c.start == START and c.end == START + 0.1
    assert c.velocity is None and c.acceleration is None and np.all(c.effort == 0)
    p, v, a, e = c.sample(START + 0.05)
    assert np.array_equal(p, [0.1, 0.2, 0.3, 0.4]) and np.all(v == 0) and np.all(a == 0) and np.all(e == 0)


@pytest.mark.parametrize("case, match", [
    ("names", "are not"), ("missing_name", "are not"), ("duplicate_name", "are not"), ("no_points", "no points"),
    ("pos_len", "3 positions for 4"), ("vel_len", "2 velocities for 4"), ("vel_some", "on every point"),
    ("acc_len", "5 accelerations"), ("eff_len", "1 effort"), ("acc_no_vel", "accelerations but no velocities"),
    ("nan_pos", "point 1: non-finite positions"), ("inf_vel", "non-finite velocities"),
    ("nan_eff", "non-finite effort"), ("time_equal", "not strictly increasing"),
    ("time_back", "not strictly increasing: point 2")])
def test_bad_messages_raise_a_one_line_reason(case, match):
    pts = good_points()
    names = list(JOINTS)
    if case == "names":
        names[0] = "left_ankle"
    elif case == "missing_name":
        names = names[:3]
    elif case == "duplicate_name":
        names[1] = names[0]
    elif case == "no_points":
        pts = []
    elif case == "pos_len":
        pts[1].positions = pts[1].positions[:3]
    elif case == "vel_len":
        pts[0].velocities = [0.0, 0.0]
    elif case == "vel_some":
        pts[2].velocities = []
    elif case == "acc_len":
        pts[1].accelerations = [0.0] * 5
    elif case == "eff_len":
        pts[1].effort = [0.0]
    elif case == "acc_no_vel":
        for p in pts:
            p.velocities = []
    elif case == "nan_pos":
        pts[1].positions[2] = float("nan")
    elif case == "inf_vel":
        pts[2].velocities[0] = float("inf")
    elif case == "nan_eff":
        pts[0].effort[3] = float("nan")
    elif case == "time_equal":
        pts[1].time_from_start = stamp(0.0)
    elif case == "time_back":
        pts[2].time_from_start = stamp(0.005)
    with pytest.raises(ValueError, match=match) as exc:
        chunk_from_msg(msg(pts, names=names), JOINTS, 0.1, now=START)
    assert "\n" not in str(exc.value)
    # NaN/inf is the source's fault (the controller faults on it); the rest is a message to ignore
    assert isinstance(exc.value, NonFiniteReference) == case.startswith(("nan", "inf"))


def test_real_jointtrajectory_message_converts():
    """The duck typing holds for trajectory_msgs' own classes."""
    from builtin_interfaces.msg import Duration, Time
    from std_msgs.msg import Header
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    m = JointTrajectory(header=Header(stamp=Time(sec=1_700_000_000, nanosec=500_000_000)), joint_names=list(JOINTS),
                        points=[JointTrajectoryPoint(positions=[0.0] * 4, time_from_start=Duration(nanosec=0)),
                                JointTrajectoryPoint(positions=[1.0] * 4, time_from_start=Duration(nanosec=10_000_000))])
    c = chunk_from_msg(m, JOINTS, 0.1, now=0.0)
    assert c.start == 1_700_000_000.5
    when = c.start + 0.005
    assert c.sample(when)[0] == pytest.approx([(when - c.start) / 0.01] * 4, rel=1e-9)
