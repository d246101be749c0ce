"""The model node's parameters (rclpy-free): every key of config/exo_model.yaml under its own name,
as ROS names a nested file's keys (``gait.speed_m_s``, ``model_node.publish_rate_hz``,
``subject.mass_kg`` ...), so that ``--params-file exo_model.yaml`` reaches the node; descriptions
from the file's comments, ranges from the code that enforces them.

Settable at run time (applied at the next stride boundary): ``gait.speed_m_s``,
``model_node.assist_ratio``, ``model_node.load``; every other one is read at start (read-only).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from exo_common import param_file
from exo_common.param_spec import NON_NEGATIVE, POSITIVE, Rule, Spec, fmt_value, specs_from_file
from exo_common.param_spec import check_file as check_file_values
from exo_common.periodic import FIFO_PRIORITIES

from . import params
from .knee_linkage import KNEE_DOMAIN, KneeLinkage
from .gait import speed_range
from .reference_stream import MAX_PUBLISH_RATE_HZ, check_stream_parameters
from .walk import ASSIST_RANGE, LOADS

SPEED, ASSIST, LOAD = "gait.speed_m_s", "model_node.assist_ratio", "model_node.load"
STREAM = tuple(f"model_node.{k}" for k in ("publish_rate_hz", "horizon_s", "point_period_s", "step_s"))


def _increasing_pair(v) -> None:
    if not v[0] < v[1]:
        raise ValueError(f"must be [low, high] with low < high, got {list(v)}")


def rules(p: dict) -> dict[str, Rule]:
    """name -> Rule for the parameter mapping ``p`` (the speed range is its gait data's)."""
    lo, hi = speed_range(p)
    out = {SPEED: Rule(low=lo, high=hi, settable=True, note="the speeds of the gait data's cadence table"),
           ASSIST: Rule(low=ASSIST_RANGE[0], high=ASSIST_RANGE[1], settable=True),
           LOAD: Rule(choices=LOADS, settable=True),
           "model_node.publish_rate_hz": Rule(above=0.0, high=MAX_PUBLISH_RATE_HZ,
                                              note="a chunk stream: the controller interpolates"),
           "model_node.loop_priority": Rule(low=FIFO_PRIORITIES[0], high=FIFO_PRIORITIES[1],
                                            note="SCHED_FIFO, 0 = normal scheduling"),
           "model_node.ramp_time_s": POSITIVE,
           **{k: POSITIVE for k in STREAM[1:]}}
    out.update({f"joint_ranges_deg.{k}": Rule(length=2, check=_increasing_pair) for k in p["joint_ranges_deg"]})
    # the body and the machine: sizes and masses
    out.update({k: POSITIVE for k in ("subject.height_m", "subject.mass_kg", "gait.source_speed_m_s",
                                      "gait.lowpass_cutoff_hz", "gait.stance_grf_threshold_N_per_kg",
                                      "gait.clip_smoothing_deg")})
    out.update({f"exo.link_lengths_m.{k}": POSITIVE for k in p["exo"]["link_lengths_m"]})
    out.update({f"exo.part_masses_kg.{k}": NON_NEGATIVE for k in p["exo"]["part_masses_kg"]})
    out.update({f"knee_linkage.{k}": POSITIVE for k in ("l_AB_m", "l_BC_m", "l_CD_m", "l_AF_m")})
    out["gait.harmonics"] = Rule(low=1)
    out["ground_model.cop_min_grf_N_per_kg"] = NON_NEGATIVE
    return out


def specs(path=None) -> list[Spec]:
    """The node's parameter specs from the parameter file at ``path`` (default: the package's)."""
    path = path or params.config_path()
    return specs_from_file(path, rules(params.load(path)))


def check(values: dict) -> None:
    """ValueError (one line) unless the chunk stream's parameters fit together (publish rate,
    horizon of >= 2 publish periods, point period a multiple of the step; reference_stream) and
    the knee geometry drives the knee over its motion range (check_knee)."""
    check_stream_parameters(*(values[k] for k in STREAM))
    for joint in ("hip", "knee"):   # the modules drive the joint only within its mechanical range
        assist, motion = values[f"joint_ranges_deg.{joint}_assist"], values[f"joint_ranges_deg.{joint}_motion"]
        if not motion[0] <= assist[0] < assist[1] <= motion[1]:
            raise ValueError(f"joint_ranges_deg.{joint}_assist:={fmt_value(list(assist))} refused: must lie within "
                             f"joint_ranges_deg.{joint}_motion {fmt_value(list(motion))}")
    check_knee(values)


def check_knee(values: dict) -> None:
    """ValueError (one line naming the keys and values) unless the knee_linkage.* geometry of the
    flat ``values`` closes its loop, maps monotonically and transmits over joint_ranges_deg.knee_motion
    (KneeLinkage.motion_problem). The controller checks the same before its bus starts."""
    nested = param_file.unflatten({k: v for k, v in values.items() if k.startswith(("knee_linkage.", "joint_ranges_deg."))})
    motion = nested["joint_ranges_deg"]["knee_motion"]
    lo, hi = np.rad2deg(KNEE_DOMAIN)
    if not lo <= motion[0] < motion[1] <= hi:
        raise ValueError(f"joint_ranges_deg.knee_motion:={fmt_value(list(motion))} refused: must lie within the "
                         f"knee maps' domain [{lo:g}, {hi:g}] deg (knee_linkage.KNEE_DOMAIN)")
    try:
        why = KneeLinkage.from_parameters(nested).motion_problem(np.deg2rad(motion))
    except (ValueError, ZeroDivisionError, FloatingPointError) as exc:
        why = str(exc)
    if why:
        geometry = ", ".join(f"{k}={v:g}" for k, v in nested["knee_linkage"].items())
        raise ValueError(f"knee_linkage ({geometry}) refused over joint_ranges_deg.knee_motion "
                         f"{fmt_value(list(motion))}: {why}; tools/design_knee_linkage.py searches a geometry that does")


def check_file(path=None) -> None:
    """The model's parameter file at ``path`` (default: the package's) as the node checks it: every
    key against its rule, then ``check``; ValueError, one line naming the file, key and value."""
    path = Path(path or params.config_path())
    values = {s.name: s.default for s in check_file_values(path, rules(params.load(path)))}
    try:
        check(values)
    except ValueError as exc:
        raise ValueError(f"{path.name}: {exc}") from None
