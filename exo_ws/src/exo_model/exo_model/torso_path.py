"""Path of the torso centre of mass over strides (the paper's Fig. 13), from the models' kinematics.

Each foot on the ground is a fixed ankle point; the torso COM is reached from a grounded ankle
through that leg's chain (shank, thigh, torso upright, as in the dynamics). A foot's ankle point is
set when it lands, from the leg already on the ground, so the path needs no assumed step length;
in double support the COM is blended linearly over the phase from the hind leg's chain to the front
one's (the two chains of measured joint angles do not close exactly). The mean forward speed that
results can then be compared with the walking speed the reference was built for.
Output in REP-103 sense: forward (m, from the first stance ankle) and height above the floor (m).
"""
from __future__ import annotations

import numpy as np

from . import params as _params
from .gait import DOUBLE, SINGLE_LEFT, SINGLE_RIGHT, GaitReference
from .segments import leg_and_torso_segments


def _com_from_ankle(hip, knee, shank, thigh, d_torso):
    """COM of the torso relative to a grounded ankle (forward, up), torso upright."""
    th1, th2 = -(hip + knee), -hip
    x = shank * np.sin(th1) + thigh * np.sin(th2)
    y = shank * np.cos(th1) + thigh * np.cos(th2) + d_torso
    return np.stack([x, y], axis=-1)


def torso_com_path(ref: GaitReference | None = None, p: dict | None = None, strides: int = 3,
                   samples_per_stride: int = 400):
    """(t s, forward m, up m) of the torso COM over ``strides`` strides starting at right heel strike."""
    p = p or _params.load()
    ref = ref or GaitReference.from_parameters(p)
    L = p["exo"]["link_lengths_m"]
    seg = leg_and_torso_segments(p)
    n = strides * samples_per_stride
    t = np.arange(n) / samples_per_stride * ref.stride_time
    pos = ref.evaluate(t)[0]
    phase, support = ref.phase(t), ref.support(ref.phase(t))
    com = {leg: _com_from_ankle(pos[:, o], pos[:, o + 1], L["ankle_knee"], L["knee_hip"], seg["torso"].com)
           for leg, o in (("left", 0), ("right", 3))}
    e = ref.events
    ankle = {"right": 0.0, "left": None}
    on_prev = {"right": True, "left": True}
    out = np.zeros((n, 2))
    for i in range(n):
        on = {"right": support[i] != SINGLE_LEFT, "left": support[i] != SINGLE_RIGHT}
        for leg, other in (("right", "left"), ("left", "right")):
            if (on[leg] and not on_prev[leg]) or ankle[leg] is None:
                # lands: its ankle is where the chain of the grounded leg puts it
                ankle[leg] = ankle[other] + com[other][i, 0] - com[leg][i, 0]
        on_prev = on
        if support[i] == DOUBLE:
            hind_right = ref.hind_leg_is_right(phase[i])
            hind, front = ("right", "left") if hind_right else ("left", "right")
            start, end = ((e["left_heel_strike"], e["right_toe_off"]) if hind_right
                          else (0.0, e["left_toe_off"]))
            w = np.clip((phase[i] - start) / (end - start), 0.0, 1.0)
            ph = [com[leg][i] + np.array([ankle[leg], 0.0]) for leg in (hind, front)]
            out[i] = (1 - w) * ph[0] + w * ph[1]
        else:
            leg = "right" if support[i] == SINGLE_RIGHT else "left"
            out[i] = com[leg][i] + np.array([ankle[leg], 0.0])
    out[:, 1] += L["foot_ankle"]
    return t, out[:, 0], out[:, 1]
