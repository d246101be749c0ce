"""The model node's parameters (rclpy-free): every key of config/exo_model.yaml under its own name,
as ROS names a nested file's keys (``gait.speed_m_s``, ``model_node.publish_rate_hz``,
``subject.mass_kg`` ...), so that ``--params-file exo_model.yaml`` reaches the node; descriptions
from the file's comments, ranges from the code that enforces them.

Settable at run time (applied at the next stride boundary): ``gait.speed_m_s``,
``model_node.assist_ratio``, ``model_node.load``; every other one is read at start (read-only).
"""
from __future__ import annotations

from exo_common.param_spec import POSITIVE, Rule, Spec, specs_from_file
from exo_common.periodic import FIFO_PRIORITIES

from . import params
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
    return out


def specs(path=None) -> list[Spec]:
    """The node's parameter specs from the parameter file at ``path`` (default: the package's)."""
    path = path or params.config_path()
    return specs_from_file(path, rules(params.load(path)))


def check(values: dict) -> None:
    """ValueError (one line) unless the chunk stream's parameters fit together (publish rate,
    horizon of >= 2 publish periods, point period a multiple of the step; reference_stream)."""
    check_stream_parameters(*(values[k] for k in STREAM))
