"""The controller node's parameter specs: exo_control.yaml's keys and the ranges and
geometry it takes from exo_model.yaml, every one described, read-only, its default allowed."""
from exo_common import param_file
from exo_control import params
from exo_model import params as model_params


def test_controller_specs():
    specs = {s.name: s for s in params.node_specs()}
    model = param_file.flatten(model_params.load())
    own = set(param_file.flatten(params.load()))
    taken = {k for k in model if k.split(".")[0] in ("joint_ranges_deg", "knee_linkage")}
    assert set(specs) == own | taken
    assert "joint_ranges_deg.knee_motion" in specs and specs["joint_ranges_deg.knee_motion"].default == [-90.0, 0.0]
    for s in specs.values():
        assert s.description and s.read_only and s.refusal(s.default) is None, s.name
    assert specs["kp_Nm_per_rad"].refusal([1.0, 2.0]) == \
        "must have 4 entries, got 2 (one per joint, exo_model's joints order)"
    assert specs["joint_ranges_deg.hip_motion"].refusal([10.0, -10.0]).startswith("must be [low, high]")
