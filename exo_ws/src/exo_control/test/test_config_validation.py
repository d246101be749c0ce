"""exo_control.yaml refused at start, one line naming the file, the key, the value and what is
allowed (params.check_file: what the controller node checks before the control process's bus
starts); and the controller's check of exo_model's knee geometry it takes as its own parameters."""
import copy

import pytest
import yaml

from exo_common import param_file
from exo_control import params
from exo_model import params as model_params


def write_edited(tmp_path, **change):
    doc = copy.deepcopy(param_file.load(params.config_path()))
    assert set(change) <= set(doc), set(change) - set(doc)
    path = tmp_path / "exo_control.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": {**doc, **change}}}, sort_keys=False))
    return path


CASES = [   # (what, change, the line after "exo_control.yaml: ")
    ("a negative gain", {"kp_Nm_per_rad": [-100.0, 100.0, 100.0, 100.0]},
     "kp_Nm_per_rad:=[-100.0, 100.0, 100.0, 100.0] refused: entry 0 (-100.0) must be >= 0 N m/rad"),
    ("a gain missing for a joint", {"kd_Nms_per_rad": [1.0, 1.0, 1.0]},
     "kd_Nms_per_rad:=[1.0, 1.0, 1.0] refused: must have 4 entries, got 3 (one per joint, exo_model's joints order)"),
    ("a torque limit of zero", {"torque_limit_Nm": [0.0, 60.0, 60.0, 60.0]},
     "torque_limit_Nm:=[0.0, 60.0, 60.0, 60.0] refused: entry 0 (0.0) must be > 0 N m"),
    ("a negative speed limit", {"speed_limit_rad_s": [-6.0, 6.0, 6.0, 6.0]},
     "speed_limit_rad_s:=[-6.0, 6.0, 6.0, 6.0] refused: entry 0 (-6.0) must be > 0 rad/s"),
    ("a negative motion margin", {"motion_margin_deg": -3.0}, "motion_margin_deg:=-3.0 refused: must be >= 0 deg"),
    ("a reference timeout of zero", {"reference_timeout_s": 0.0}, "reference_timeout_s:=0.0 refused: must be > 0 s"),
]


@pytest.mark.parametrize("what,change,line", CASES, ids=[c[0] for c in CASES])
def test_a_bad_file_is_refused_in_one_line(tmp_path, what, change, line):
    with pytest.raises(ValueError) as exc:
        params.check_file(write_edited(tmp_path, **change))
    assert str(exc.value).startswith("exo_control.yaml: " + line), str(exc.value)


def test_the_controller_refuses_a_knee_geometry_that_does_not_close():
    flat = param_file.flatten({k: model_params.load()[k] for k in params.MODEL_KEYS})
    params.check(flat)   # the model's own file passes
    with pytest.raises(ValueError, match=r"knee_linkage \(.*l_AF_m=0.01.*\) refused .* the loop does not close"):
        params.check({**flat, "knee_linkage.l_AF_m": 0.01})


def test_the_packages_file_passes():
    params.check_file()
