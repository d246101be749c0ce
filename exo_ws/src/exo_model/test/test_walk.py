"""The model node's reference: ramps without steps, changes at stride boundaries, stop."""
import copy

import numpy as np
import pytest

from exo_model import params
from exo_model.walk import WalkReference

DT = 0.002


def run(w, n):
    return [w.step(DT) for _ in range(n)]


def arr(samples, field):
    return np.array([getattr(s, field) for s in samples])


def test_ramp_in_has_no_step_and_is_consistent():
    w = WalkReference()
    run(w, 50)
    w.start()
    S = run(w, 2500)
    pos, vel, acc = arr(S, "position"), arr(S, "velocity"), arr(S, "acceleration")
    assert np.abs(arr(S[:1], "position")).max() < 1e-6       # starts from standing
    assert (np.diff(pos, axis=0) / DT) == pytest.approx((vel[1:] + vel[:-1]) / 2, abs=2e-3)
    assert (np.diff(vel, axis=0) / DT) == pytest.approx((acc[1:] + acc[:-1]) / 2, abs=0.2)
    assert S[-1].blend == 1.0 and S[-1].walking


def test_speed_change_waits_for_the_stride_boundary_and_is_smooth():
    w = WalkReference()
    w.start()
    run(w, 1500)
    stride = w.stride
    w.set_speed(1.0)
    S = run(w, 3000)
    first = next(i for i, s in enumerate(S) if s.stride > stride)
    assert all(s.speed == 0.8 for s in S[:first]) and S[first].speed == 1.0
    vel, acc = arr(S, "velocity"), arr(S, "acceleration")
    # velocity stays the integral of the acceleration through the change: no step in velocity
    assert (np.diff(vel, axis=0) / DT) == pytest.approx((acc[1:] + acc[:-1]) / 2, abs=0.2)
    assert S[-1].stride > stride + 1 and S[-1].speed == 1.0
    with pytest.raises(ValueError, match="outside"):
        w.set_speed(3.0)
    with pytest.raises(ValueError, match="0..1"):
        w.set_assist(1.5)


def test_stop_ramps_out_to_standing():
    w = WalkReference()
    w.start()
    run(w, 2000)
    w.stop()
    S = run(w, 4000)
    assert not S[-1].walking and S[-1].blend == 0.0
    assert np.abs(S[-1].position).max() < 1e-9
    assert np.abs(np.diff(arr(S, "position"), axis=0)).max() < 0.02


def test_assist_ratio_scales_the_feed_forward_and_suspended_load():
    p = copy.deepcopy(params.load())
    p["model_node"]["load"] = "suspended"
    full, half = WalkReference(p, assist=1.0), WalkReference(p, assist=0.5)
    for w in (full, half):
        w.start()
    a, b = run(full, 600)[-1], run(half, 600)[-1]
    assert b.effort == pytest.approx(0.5 * a.effort)
    with pytest.raises(ValueError, match="load"):
        p["model_node"]["load"] = "water"
        WalkReference(p)


def test_load_modes_default_and_bad_input():
    assert params.load()["model_node"]["load"] == "ground"
    assert WalkReference().load == "ground"
    w = WalkReference()
    with pytest.raises(ValueError, match="ground_paper"):
        w.set_load("water")


def test_ground_load_in_the_walk_equals_the_vectorised_cycle():
    """The node's per-step path and the report's vectorised path give the same torques once the
    ramp-in is over (phase, period, torso and forces as in requirements.compute_cycle)."""
    from exo_model.requirements import compute_cycle

    w = WalkReference()
    w.start()
    S = run(w, 3000)[-200:]
    assert all(s.blend == 1.0 for s in S)
    cyc = compute_cycle(w.ref, w.p, n=2000, load="ground")
    cols = [list(cyc.column(j) for j in w.joints)]
    for s in S[::20]:
        k = int(round(s.phase * 2000)) % 2000
        # the cycle is sampled every 1/2000 of a phase: compare with the nearest sample
        tol = np.abs(np.diff(cyc.torque[:, cols[0]], axis=0)).max() + 1e-9
        assert s.effort == pytest.approx(cyc.torque[k, cols[0]], abs=tol)


@pytest.mark.parametrize("new", ["suspended", "ground_paper"])
def test_load_switch_waits_for_the_stride_boundary_and_has_no_step(new):
    """The switch takes effect at the next stride boundary and is cross-faded: no step there,
    where an abrupt switch would jump by the models' difference (tens of N m). ground and
    suspended are both smooth, so the whole fade is; the paper model has its own support-switch
    steps (tens of N m), so for it the boundary sample is checked."""
    w, same = WalkReference(), WalkReference()
    for x in (w, same):
        x.start()
        run(x, 2500)
    stride = w.stride
    w.set_load(new)
    S, R = run(w, 2200), run(same, 2200)
    first = next(i for i, s in enumerate(S) if s.stride > stride)
    assert w.load == new and w._load_from == "ground" and same.load == "ground"
    eff, eff_same = arr(S, "effort"), arr(R, "effort")
    assert eff[:first] == pytest.approx(eff_same[:first], abs=1e-9)     # unchanged before the boundary
    other = WalkReference(_with_load(new))
    assert np.abs(other._torque(new, *_motion(w, S[first]))[w._cols] - eff_same[first]).max() > 10.0
    steps = np.abs(np.diff(eff, axis=0))
    assert steps[first - 3:first + 3].max() < 3.0
    if new == "suspended":   # no larger change per step than either model has on its own
        alone = WalkReference(_with_load(new))
        alone.start()
        own = max(np.abs(np.diff(arr(run(alone, 4700)[2500:], "effort"), axis=0)).max(),
                  np.abs(np.diff(eff_same, axis=0)).max())
        assert steps.max() <= own + 0.5
    assert eff[-1] == pytest.approx(other._torque(new, *_motion(w, S[-1]))[w._cols], abs=1e-9)


def _with_load(load):
    p = copy.deepcopy(params.load())
    p["model_node"]["load"] = load
    return p


def _motion(w, s):
    """(pos, vel, acc, support, period, blend) of WalkReference._torque for sample s of w, at the
    steady walk (blend 1, constant speed)."""
    from exo_model.gait import JOINT_NAMES
    from exo_model.walk import blend_motion

    rate = 1.0 / w.ref.stride_time
    g, gd, gdd = w.ref.evaluate_phase(np.array([s.phase]))
    blend = (rate, 0.0, 1.0, 0.0, 0.0)
    pos, vel, acc = blend_motion(g[0], gd[0], gdd[0], *blend)
    w.phase = s.phase
    assert len(pos) == len(JOINT_NAMES)
    return pos, vel, acc, s.support, w.ref.stride_time, blend


def test_the_joints_are_the_contracts(tmp_path):
    """exo_model's parameters carry the graph's joints (exo_common.contract); a file that lists
    others is refused in one line."""
    from exo_common import contract
    assert params.load()["joints"] == list(contract.JOINTS)
    text = params.config_path().read_text().replace(
        "  ros__parameters:\n", "  ros__parameters:\n    joints: [left_knee, left_hip, right_hip, right_knee]\n", 1)
    bad = tmp_path / "exo_model.yaml"
    bad.write_text(text)
    with pytest.raises(ValueError, match="differ from the graph's") as err:
        params.load(bad)
    assert "\n" not in str(err.value)
    good = tmp_path / "listed.yaml"
    good.write_text(text.replace("[left_knee, left_hip, right_hip, right_knee]", "[left_hip, left_knee, right_hip, right_knee]"))
    assert params.load(good)["joints"] == list(contract.JOINTS)
