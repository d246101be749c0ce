"""Motor-module torque and speed requirements over one gait cycle (paper Sec. III.C, Figs. 11-14).

Joint side: hip and knee torques of both legs from the chosen model (``load``):
- "ground" (default): the ground model with the measured ground reaction (ground.py,
  ground_feed_forward.py);
- "ground_paper": the paper's Lagrange models, switching by the support schedule of the gait
  reference: single support -> SingleSupportModel with the stance leg as rods 1-2; double support
  -> DoubleSupportModel (two 3-rod chains, upper body split by Eq. 27).
"Motor side" is the module's output shaft: rod AF for the knee (angle, speed and torque through the
knee linkage, virtual work), the joint itself for the hip. Power = torque x speed (W, + = the
module delivers energy). Torques: N m, + in the + angle sense (hip flexion, knee extension).

The torque at a joint is what the joint must produce to follow the reference (muscles plus
module): the module requirement at full assistance (assist ratio 1).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import params as _params
from .dynamics import DoubleSupportModel, SingleSupportModel
from .gait import DOUBLE, JOINT_NAMES, SINGLE_LEFT, SINGLE_RIGHT, GaitReference
from .ground_feed_forward import GroundFeedForward
from .knee_linkage import KneeLinkage

MODULES = ("hip", "knee")
#: Models of a person walking that the requirements can be computed from.
WALKING_LOADS = ("ground", "ground_paper")
_COL = {n: i for i, n in enumerate(JOINT_NAMES)}


def leg_columns(arr, leg):
    """(hip, knee, ankle) columns of one leg."""
    return [arr[..., _COL[f"{leg}_{j}"]] for j in ("hip", "knee", "ankle")]


def single_support_q(stance, swing):
    """q of SingleSupportModel (..., 6) from (hip, knee, ankle) of the stance and swing legs, with
    the torso upright: the stance shank angle is then -(hip + knee), and q6 = -dorsiflexion."""
    s_hip, s_knee, _ = stance
    w_hip, w_knee, w_ankle = swing
    return np.stack([-(s_hip + s_knee), s_knee, s_hip, w_hip, w_knee, -w_ankle], axis=-1)


def chain_q(leg):
    """q of a DoubleSupportChain (..., 3) from (hip, knee, ankle) of that leg, torso upright."""
    hip, knee, _ = leg
    return np.stack([-(hip + knee), knee, hip], axis=-1)


@dataclass
class Cycle:
    """One gait cycle sampled uniformly in time. Arrays (N,) or (N, 6) with JOINT_NAMES columns."""

    t: np.ndarray
    phase: np.ndarray
    support: np.ndarray
    angle: np.ndarray  # rad
    speed: np.ndarray  # rad/s
    torque: np.ndarray  # N m (joint side; ankles included for completeness)
    motor_angle: np.ndarray  # rad, module output (hip columns = joint, knee columns = alpha_k)
    motor_speed: np.ndarray
    motor_torque: np.ndarray

    def column(self, name: str) -> int:
        return _COL[name]


class InverseDynamics:
    """Joint torques of both legs for given joint trajectories and support states (N m, (N, 6) in
    JOINT_NAMES columns): single support -> SingleSupportModel, double support -> two chains."""

    def __init__(self, p: dict | None = None):
        p = p or _params.load()
        self.ss, self.ds = SingleSupportModel.from_parameters(p), DoubleSupportModel(p)

    def __call__(self, pos, vel, acc, support, hind_right):
        pos, vel, acc = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (pos, vel, acc))
        support, hind_right = np.atleast_1d(support), np.atleast_1d(hind_right)
        tau = np.zeros_like(pos)
        for state, stance, swing in ((SINGLE_RIGHT, "right", "left"), (SINGLE_LEFT, "left", "right")):
            m = support == state
            if not m.any():
                continue
            q, qd, qdd = (single_support_q(leg_columns(a[m], stance), leg_columns(a[m], swing))
                          for a in (pos, vel, acc))
            tq = self.ss.inverse_dynamics(q, qd, qdd)
            for k, name in enumerate((f"{stance}_ankle", f"{stance}_knee", f"{stance}_hip",
                                      f"{swing}_hip", f"{swing}_knee")):
                tau[m, _COL[name]] = tq[:, k]
            tau[m, _COL[f"{swing}_ankle"]] = -tq[:, 5]  # q6 = -dorsiflexion
        m = support == DOUBLE
        for front, hind, sel in (("left", "right", hind_right), ("right", "left", ~hind_right)):
            idx = np.flatnonzero(m & sel)
            if idx.size == 0:
                continue
            qf, qdf, qddf = (chain_q(leg_columns(a[idx], front)) for a in (pos, vel, acc))
            qh, qdh, qddh = (chain_q(leg_columns(a[idx], hind)) for a in (pos, vel, acc))
            tf, th = self.ds.inverse_dynamics(qf, qdf, qddf, qh, qdh, qddh)
            for leg, tq in ((front, tf), (hind, th)):
                for k, j in enumerate(("ankle", "knee", "hip")):
                    tau[idx, _COL[f"{leg}_{j}"]] = tq[:, k]
        return tau


def check_load(load: str) -> str:
    if load not in WALKING_LOADS:
        raise ValueError(f"load must be one of {', '.join(WALKING_LOADS)}; got {load!r}")
    return load


def joint_torques(ref: GaitReference, t, p: dict | None = None, dynamics=None, load: str = "ground"):
    """Joint torques (N m, (N, 6) JOINT_NAMES) at times t following the reference, by the model
    ``load``; ``dynamics`` (an InverseDynamics or a GroundFeedForward to match) saves building it."""
    pos, vel, acc = ref.evaluate(t)
    phase = ref.phase(t)
    support = ref.support(phase)
    if check_load(load) == "ground_paper":
        dynamics = dynamics or InverseDynamics(p)
        return dynamics(pos, vel, acc, support, ref.hind_leg_is_right(phase)), pos, vel, support
    dynamics = dynamics or GroundFeedForward(p)
    T = ref.stride_time
    th, d1, d2 = dynamics.torso_phase(phase)
    return dynamics(pos, vel, acc, (th, d1 / T, d2 / T**2), phase, T), pos, vel, support


def compute_cycle(ref: GaitReference | None = None, p: dict | None = None, n: int = 1000,
                  linkage: KneeLinkage | None = None, load: str = "ground") -> Cycle:
    p = p or _params.load()
    ref = ref or GaitReference.from_parameters(p)
    linkage = linkage or KneeLinkage.from_parameters(p)
    t = np.arange(n) / n * ref.stride_time
    tau, pos, vel, support = joint_torques(ref, t, p, load=load)
    m_ang, m_spd, m_tau = pos.copy(), vel.copy(), tau.copy()
    for leg in ("left", "right"):
        k = _COL[f"{leg}_knee"]
        m_ang[:, k] = linkage.motor_angle(pos[:, k])
        m_spd[:, k] = linkage.motor_speed(pos[:, k], vel[:, k])
        m_tau[:, k] = linkage.motor_torque(pos[:, k], tau[:, k])
    return Cycle(t, ref.phase(t), support, pos, vel, tau, m_ang, m_spd, m_tau)


def _stats(angle, speed, torque) -> dict:
    power = torque * speed
    return {"peak_torque_Nm": float(np.abs(torque).max()),
            "rms_torque_Nm": float(np.sqrt(np.mean(torque**2))),
            "peak_speed_rad_s": float(np.abs(speed).max()),
            "peak_speed_rpm": float(np.abs(speed).max() * 60.0 / (2.0 * np.pi)),
            "peak_power_W": float(np.abs(power).max()),
            "range_deg": [float(np.rad2deg(angle.min())), float(np.rad2deg(angle.max()))]}


def summarize(cycle: Cycle) -> dict:
    """Per module type (both legs pooled): joint- and motor-side peak/RMS torque, peak speed, power."""
    out = {"modules": {}, "joints": {}}
    for mod in MODULES:
        cols = [_COL[f"{leg}_{mod}"] for leg in ("left", "right")]
        out["joints"][mod] = _stats(cycle.angle[:, cols], cycle.speed[:, cols], cycle.torque[:, cols])
        out["modules"][mod] = _stats(cycle.motor_angle[:, cols], cycle.motor_speed[:, cols],
                                     cycle.motor_torque[:, cols])
    return out


def torque_speed_envelope(speed, torque, bins: int = 12):
    """Largest |torque| needed at each |speed| (N m vs rad/s): the module's required operating
    envelope, as (speed bin upper edges, max |torque| at or above that speed)."""
    s, tq = np.abs(np.ravel(speed)), np.abs(np.ravel(torque))
    edges = np.linspace(0.0, s.max(), bins + 1)[1:]
    return edges, np.array([tq[s >= e - edges[0]].max() for e in edges])
