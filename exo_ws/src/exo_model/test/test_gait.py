"""Gait reference against the data file read independently here, and its smoothness and schedule."""
import numpy as np
import pytest
import yaml

from exo_model import params
from exo_model.gait import DOUBLE, JOINT_NAMES, SINGLE_LEFT, SINGLE_RIGHT, GaitReference

COL = {n: i for i, n in enumerate(JOINT_NAMES)}


@pytest.fixture(scope="module")
def ref():
    return GaitReference.from_parameters()


def test_stride_time_from_the_subjects_cadence(ref):
    # the dataset's own metadata: 86.75 steps/min at 0.85 m/s
    assert GaitReference.from_parameters(speed=0.85).stride_time == pytest.approx(120 / 86.75, rel=1e-3)
    assert 120 / 86.75 < ref.stride_time < 120 / 81.63   # 0.8 m/s lies between 0.67 and 0.85
    with pytest.raises(ValueError, match="m/s"):
        GaitReference.from_parameters(speed=3.0)
    with pytest.raises(ValueError, match="positive"):
        GaitReference.from_parameters(speed=float("nan"))


@pytest.mark.parametrize("leg,offset", [("right", 0.0), ("left", 0.5)])
def test_curves_follow_the_data_in_the_papers_signs(ref, leg, offset, gait_csv):
    d = gait_csv(leg)
    ph = d["gait_cycle_percent"][:100] / 100 + offset
    pos = ref.evaluate_phase(ph, clip=False)[0]
    hip = np.rad2deg(pos[:, COL[f"{leg}_hip"]])
    knee = np.rad2deg(pos[:, COL[f"{leg}_knee"]])
    ankle = np.rad2deg(pos[:, COL[f"{leg}_ankle"]])
    for got, want in ((hip, d["hip_flexion_deg"] - d["pelvis_tilt_deg"]),
                      (knee, -d["knee_flexion_deg"]), (ankle, d["ankle_dorsiflexion_deg"])):
        err = got - want[:100]
        assert np.sqrt(np.mean(err**2)) < 0.7 and np.abs(err).max() < 2.5
    assert knee.min() < -55  # swing flexion is negative in the paper's convention


def test_velocity_and_acceleration_are_the_derivatives_and_periodic(ref):
    T = ref.stride_time
    t = np.linspace(-0.1, 2.1 * T, 4001)  # across cycle boundaries
    h = 1e-5
    p0, v0, a0 = ref.evaluate(t, clip=False)
    vp, vm = ref.evaluate(t + h, clip=False)[1], ref.evaluate(t - h, clip=False)[1]
    pp, pm = ref.evaluate(t + h, clip=False)[0], ref.evaluate(t - h, clip=False)[0]
    assert v0 == pytest.approx((pp - pm) / (2 * h), abs=1e-5)
    assert a0 == pytest.approx((vp - vm) / (2 * h), abs=1e-3)
    assert ref.evaluate(t + T, clip=False)[2] == pytest.approx(a0, abs=1e-9)


def test_support_schedule_follows_the_ground_reaction_forces(ref, gait_csv):
    thr = params.load()["gait"]["stance_grf_threshold_N_per_kg"]
    right, left = gait_csv("right"), gait_csv("left")
    right_on = right["grf_vertical_N_per_kg"][:100] > thr
    left_on = np.roll(left["grf_vertical_N_per_kg"][:100] > thr, 50)  # left cycle starts at 50 %
    ph = np.arange(100) / 100
    s = ref.support(ph)
    agree = np.mean((s == DOUBLE) == (right_on & left_on))
    assert agree >= 0.97  # event phases are interpolated between the 1 % samples
    assert np.mean(s == SINGLE_RIGHT) == pytest.approx(np.mean(right_on & ~left_on), abs=0.03)
    assert np.mean(s == SINGLE_LEFT) == pytest.approx(np.mean(left_on & ~right_on), abs=0.03)
    assert ref.events["right_toe_off"] == pytest.approx(0.62, abs=0.02)


def test_clipping_is_smooth_applied_and_reported(tmp_path):
    p = yaml.safe_load(open(params.config_path()))
    p["/**"]["ros__parameters"]["joint_ranges_deg"]["hip_assist"] = [-10.0, 15.0]
    f = tmp_path / "narrow.yaml"
    f.write_text(yaml.safe_dump(p))
    ref = GaitReference.from_parameters(params.load(f))
    t = np.linspace(0, ref.stride_time, 2001)
    pos, vel, acc = ref.evaluate(t)
    raw = ref.evaluate(t, clip=False)[0]
    hip, raw_hip = np.rad2deg(pos[:, COL["right_hip"]]), np.rad2deg(raw[:, COL["right_hip"]])
    assert hip.max() <= 15.0 and hip.min() >= -10.0
    w = np.rad2deg(ref.clip_width)
    assert hip.max() > 15.0 - w and hip.min() < -10.0 + w
    far = (raw_hip < 15.0 - 6 * w) & (raw_hip > -10.0 + 6 * w)  # 6 smoothing widths from a limit
    assert hip[far] == pytest.approx(raw_hip[far], abs=0.01)
    # velocity and acceleration stay the derivatives of the clipped position (no steps)
    h = 1e-5
    fd = (ref.evaluate(t + h)[0] - ref.evaluate(t - h)[0]) / (2 * h)
    assert vel == pytest.approx(fd, abs=1e-4)
    fdd = (ref.evaluate(t + h)[1] - ref.evaluate(t - h)[1]) / (2 * h)
    assert acc == pytest.approx(fdd, abs=1e-2)
    rep = ref.clip_report["right_hip"]
    assert rep["clipped_fraction"] == pytest.approx(np.mean((raw_hip > 15) | (raw_hip < -10)), abs=0.01)
    assert rep["max_excess_deg"] == pytest.approx(max(raw_hip.max() - 15, -10 - raw_hip.min()), abs=0.05)
    assert rep["max_change_deg"] >= rep["max_excess_deg"]
