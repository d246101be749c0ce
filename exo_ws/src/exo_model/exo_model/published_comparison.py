"""The models against the data set's own published joint moments (its authors' 3-D inverse dynamics)
for the reference subject, at the source trial's speed and the data's 1 % samples.

Compared, per joint (hip, knee) and leg, with the published moment x the subject's mass (the paper's
70 kg; the data are per kg): the paper's pinned-ankle models (``ground_paper``, human + exo), the
ground model (``ground``, human + exo) and the ground model of the bare subject (``ground_bare``:
the exo parts removed, forces x the subject's mass). ground - ground_bare is what the exo's added
masses explain of the ground model's difference from the published moments. Kinematics: the
reference's curves without the Table 1 clip (the motion the moments were measured with).
Figures: Pearson r, RMS difference (N m), peak ratio max|model| / max|published|.
"""
from __future__ import annotations

import numpy as np

from . import params as _params
from .gait import JOINT_NAMES, LEGS, GaitReference
from .ground_feed_forward import GroundFeedForward
from .requirements import InverseDynamics

MODELS = ("ground_paper", "ground", "ground_bare")
COMPARED_JOINTS = ("hip", "knee")
_COL = {n: i for i, n in enumerate(JOINT_NAMES)}


def comparison_curves(p: dict | None = None) -> dict:
    """{'phase': (n,), 'support': (n,), 'published' and each of MODELS: (n, 6) N m in JOINT_NAMES
    columns} over the right cycle at the data's samples."""
    p = p or _params.load()
    ground = GroundFeedForward(p)
    loads = ground.loads
    ref = GaitReference.from_parameters(p, speed=float(p["gait"]["source_speed_m_s"]))
    T = ref.stride_time
    ph = np.arange(loads.samples) / loads.samples
    pos, vel, acc = ref.evaluate(ph * T, clip=False)
    th, d1, d2 = loads.torso_phase(ph)
    torso = (th, d1 / T, d2 / T**2)
    out = {"phase": ph, "support": ref.support(ph),
           "ground_paper": InverseDynamics(p)(pos, vel, acc, ref.support(ph), ref.hind_leg_is_right(ph)),
           "ground": ground(pos, vel, acc, torso, ph, T),
           "ground_bare": GroundFeedForward(p, exo=False)(pos, vel, acc, torso, ph, T)}
    mass = float(p["subject"]["mass_kg"])
    pub = np.zeros_like(pos)
    for leg in LEGS:
        for j in ("hip", "knee", "ankle"):
            pub[:, _COL[f"{leg}_{j}"]] = loads.published_moment(leg, j, ph) * mass
    out["published"] = pub
    return out


def metrics(model, published) -> dict:
    """r, RMS difference (N m), peak ratio of one curve against the published one."""
    model, published = np.asarray(model, dtype=float), np.asarray(published, dtype=float)
    return {"r": float(np.corrcoef(model, published)[0, 1]),
            "rms_Nm": float(np.sqrt(np.mean((model - published) ** 2))),
            "peak_ratio": float(np.abs(model).max() / np.abs(published).max()),
            "peak_Nm": float(np.abs(model).max()), "published_peak_Nm": float(np.abs(published).max())}


def compare(curves: dict | None = None, p: dict | None = None) -> dict:
    """{model: {leg_joint: metrics}} for MODELS and COMPARED_JOINTS, plus 'exo_share_rms_Nm':
    RMS of ground - ground_bare per leg_joint (the part the exo's masses explain)."""
    c = curves or comparison_curves(p)
    out = {m: {} for m in MODELS}
    out["exo_share_rms_Nm"] = {}
    for leg in LEGS:
        for j in COMPARED_JOINTS:
            name, i = f"{leg}_{j}", _COL[f"{leg}_{j}"]
            for m in MODELS:
                out[m][name] = metrics(c[m][:, i], c["published"][:, i])
            out["exo_share_rms_Nm"][name] = float(np.sqrt(np.mean((c["ground"][:, i] - c["ground_bare"][:, i]) ** 2)))
    return out


def event_steps(curves: dict, events: dict, window: float = 0.03) -> dict:
    """Largest sample-to-sample change (N m, at the data's 1 % spacing) within +-window of each
    support event, per curve set and JOINT_NAMES column: {curve: {event: (6,) array}}."""
    ph = curves["phase"]
    out = {}
    for key in ("published",) + MODELS:
        y = curves[key]
        step = np.abs(np.diff(np.vstack([y, y[:1]]), axis=0))      # step k: ph[k] -> ph[k+1]
        mid = np.mod(ph + 0.5 / ph.size, 1.0)
        out[key] = {}
        for ev, at in events.items():
            d = np.abs(np.mod(mid - at + 0.5, 1.0) - 0.5)
            out[key][ev] = step[d <= window].max(axis=0)
    return out


def format_table(result: dict) -> str:
    lines = [f"{'model':14s}{'joint':12s}{'r':>7s}{'RMS N m':>9s}{'peak':>8s}{'pub. peak':>10s}{'ratio':>7s}"]
    for m in MODELS:
        for name, v in result[m].items():
            lines.append(f"{m:14s}{name:12s}{v['r']:7.2f}{v['rms_Nm']:9.1f}{v['peak_Nm']:8.1f}"
                         f"{v['published_peak_Nm']:10.1f}{v['peak_ratio']:7.2f}")
    lines.append("exo's masses (RMS of ground - ground_bare, N m): " + ", ".join(
        f"{k} {v:.1f}" for k, v in result["exo_share_rms_Nm"].items()))
    return "\n".join(lines)
