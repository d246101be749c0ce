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
