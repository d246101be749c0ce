"""exo_control's parameter file (config/exo_control.yaml), read by the library and the node, and
what each of its keys allows (``rules``: the controller node's parameter descriptors and checks)."""
from __future__ import annotations

from pathlib import Path

import dataclasses

from exo_common import param_file
from exo_common.param_spec import NON_NEGATIVE, POSITIVE, Rule, Spec, specs_from_file
from exo_common.param_spec import check_file as check_file_values
from exo_model import node_parameters as model_node_parameters
from exo_model import params as model_params

#: what the controller takes from exo_model's parameter file (and enforces): its parameters too,
#: read-only, so that ``ros2 param get /exo/controller joint_ranges_deg.knee_motion`` shows it (the
#: joints are the contract's, exo_common.contract.JOINTS, no parameter)
MODEL_KEYS = ("joint_ranges_deg", "knee_linkage")


def config_path(name: str = "exo_control.yaml") -> Path:
    return param_file.package_config("exo_control", name)


def load(path: str | Path | None = None) -> dict:
    return dict(param_file.load(path or config_path()))


def rules(n_joints: int) -> dict[str, Rule]:
    """name -> Rule; the per-joint lists have ``n_joints`` entries (exo_model's joints, in its order)."""
    per_joint = "one per joint, exo_model's joints order"
    return {"kp_Nm_per_rad": Rule(low=0.0, length=n_joints, note=per_joint),
            "kd_Nms_per_rad": Rule(low=0.0, length=n_joints, note=per_joint),
            "torque_limit_Nm": Rule(above=0.0, length=n_joints, note=per_joint),
            "speed_limit_rad_s": Rule(above=0.0, length=n_joints, note=per_joint),
            "speed_filter_s": NON_NEGATIVE, "motion_margin_deg": NON_NEGATIVE,
            "reference_timeout_s": POSITIVE, "state_timeout_s": POSITIVE,
            "soft_start_s": Rule(low=0.0, note="0 = no soft start"), "recover_timeout_s": POSITIVE}


def node_specs() -> list[Spec]:
    """The controller node's parameters: this package's file and
    exo_model's ``MODEL_KEYS`` with the model's own rules and descriptions; all read at start."""
    model = [dataclasses.replace(s, description=f"(exo_model.yaml) {s.description}")
             for s in model_node_parameters.specs() if s.name.split(".")[0] in MODEL_KEYS]
    own = specs_from_file(config_path(), rules(len(model_params.load()["joints"])))
    return own + model


def check(values: dict) -> None:
    """ValueError (one line) unless the flat node values' exo_model keys (MODEL_KEYS) hold a knee
    geometry that drives the knee over its motion range (exo_model.node_parameters.check_knee)."""
    model_node_parameters.check_knee(values)


def check_file(path: str | Path | None = None) -> None:
    """exo_control's parameter file at ``path`` (default: the package's) as the controller node
    checks it, with exo_model's keys from the model's file; ValueError, one line naming the file."""
    check_file_values(path or config_path(), rules(len(model_params.load()["joints"])))
