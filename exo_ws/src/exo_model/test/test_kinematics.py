"""D-H chain against elementary transforms and against the vector sum of the dynamics' rods."""
import numpy as np
import pytest

from exo_model.kinematics import LegChain, ankle_workspace, chain_transform, dh_transform, to_rep103

RNG = np.random.default_rng(3)


def rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x=0.0, z=0.0):
    T = np.eye(4)
    T[0, 3], T[2, 3] = x, z
    return T


def test_dh_transform_is_the_product_of_eq1():
    for _ in range(5):
        alpha, l, theta, h = RNG.uniform(-2, 2, 4)
        expected = rot_x(alpha) @ trans(x=l) @ rot_z(theta) @ trans(z=h)
        assert dh_transform(alpha, l, theta, h) == pytest.approx(expected)


def test_swing_ankle_equals_the_rod_vector_sum():
    """Eq. 10 against Eq. 18's positions (x = sum l sin theta_abs forward, y = sum l cos up)."""
    chain = LegChain.from_parameters()
    for _ in range(10):
        s_shank, s_knee, s_hip, w_hip, w_knee = RNG.uniform(-0.8, 0.8, 5)
        th1 = s_shank
        th2 = th1 + s_knee
        th3 = th2 + s_hip                      # torso
        th4 = th3 - w_hip + np.pi              # q4 = th3 - th4 + pi
        th5 = th4 - w_knee                     # q5 = th4 - th5
        fwd = chain.shank * np.sin(th1) + chain.thigh * np.sin(th2) + chain.thigh * np.sin(th4) + chain.shank * np.sin(th5)
        up = chain.shank * np.cos(th1) + chain.thigh * np.cos(th2) + chain.thigh * np.cos(th4) + chain.shank * np.cos(th5)
        got = to_rep103(chain.swing_ankle(chain.dh_angles(s_shank, s_knee, s_hip, w_hip, w_knee)))
        assert got == pytest.approx([fwd, up], abs=1e-12)


def test_frames_end_at_the_ankle_and_chain_product_matches():
    chain = LegChain.from_parameters()
    th = chain.dh_angles(0.1, -0.3, 0.2, 0.4, -0.6)
    assert chain.frames(th)[-1] == pytest.approx(chain.swing_ankle(th))
    assert chain_transform(chain.alphas, chain.lengths, th[None])[0, :2, 3] == pytest.approx(chain.swing_ankle(th))


def test_workspace_bounds():
    ws = ankle_workspace(n=41)
    reach = np.hypot(ws["forward_m"], ws["up_m"])
    assert reach.max() == pytest.approx(0.372 + 0.463, abs=1e-9)       # straight knee
    # knee at -90 deg: reach = hypot(thigh, shank)
    assert reach[:, 0] == pytest.approx(np.hypot(0.372, 0.463))
    # hip 100 deg flexion, straight knee: ankle ahead and above the hip
    assert ws["forward_m"][-1, -1] > 0.8 and ws["up_m"][-1, -1] > 0.1
    # hip -30 deg extension: ankle behind
    assert ws["forward_m"][0, -1] == pytest.approx(-0.835 * np.sin(np.deg2rad(30)))
