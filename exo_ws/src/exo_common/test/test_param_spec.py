"""Parameter specs (rclpy-free): descriptions from a parameter file's comments, units from key
suffixes, and the check of values against rules -- the text a user sees when a value is refused."""
import array
import math

import pytest

from exo_common import param_file
from exo_common.param_spec import NON_NEGATIVE, POSITIVE, Rule, Spec, specs_from_file

FILE = """\
# header of the file, not of a key
/**:
  ros__parameters:
    # Actuated joints,
    # in this order.
    joints: [a, b]
    rate_hz: 50.0                # at most 50 Hz
                                 # (refused above)
    log: "x # y"                 # a '#' inside quotes is the value's
    plain: 3
    group:                       # the group's text
      speed_m_s: 0.8             # walking speed
      width: 2
      lengths_m:
        thigh: 0.46
    topics: [/a,
             /b]
    after: true                  # after a list over two lines
"""


@pytest.fixture
def path(tmp_path):
    p = tmp_path / "x.yaml"
    p.write_text(FILE)
    return p


def test_descriptions_from_comments(path):
    d = param_file.descriptions(path)
    assert d["joints"] == "Actuated joints, in this order."               # the lines above the key
    assert d["rate_hz"] == "at most 50 Hz (refused above)"                # after it, continued below
    assert d["log"] == "a '#' inside quotes is the value's"
    assert d["plain"] == ""                                               # none
    assert d["group.speed_m_s"] == "walking speed"
    assert d["group.width"] == "the group's text"                         # its parent's
    assert d["group.lengths_m.thigh"] == "the group's text"               # its grandparent's
    assert d["after"] == "after a list over two lines"
    assert "topics" in d and not any(k.startswith("/") for k in d)


def test_flatten_unflatten(path):
    p = param_file.load(path)
    flat = param_file.flatten(p)
    assert flat["group.lengths_m.thigh"] == 0.46 and flat["topics"] == ["/a", "/b"]
    assert param_file.unflatten(flat) == p


@pytest.mark.parametrize("name,unit", [("gait.speed_m_s", "m/s"), ("sync_period_s", "s"), ("kd_Nms_per_rad", "N m s/rad"),
                                       ("kp_Nm_per_rad", "N m/rad"), ("torque_limit_Nm", "N m"),
                                       ("speed_limit_rad_s", "rad/s"), ("exo.link_lengths_m.foot_ankle", "m"),
                                       ("stance_grf_threshold_N_per_kg", "N/kg"), ("publish_rate_hz", "Hz"),
                                       ("bitrate", ""), ("modules.names", "")])
def test_unit_of(name, unit):
    assert param_file.unit_of(name) == unit


def test_specs_from_file(path):
    specs = {s.name: s for s in specs_from_file(path, {"rate_hz": Rule(above=0.0, high=50.0)}, skip=("plain",))}
    assert "plain" not in specs and specs["group.lengths_m.thigh"].default == 0.46
    assert specs["group.speed_m_s"].description == "walking speed [m/s]"
    assert specs["rate_hz"].read_only and specs["rate_hz"].allowed() == "within (0, 50] Hz"
    with pytest.raises(KeyError, match="ratehz"):
        specs_from_file(path, {"ratehz": POSITIVE})   # a rule must name a key of the file


def test_refusal_bounds():
    s = Spec("gait.speed_m_s", 0.8, "walking speed", Rule(low=0.49, high=1.4, settable=True, note="the data's"))
    assert s.refusal(0.49) is None and s.refusal(1.4) is None and not s.read_only
    assert s.refusal(5.0) == "must be within [0.49, 1.4] m/s (the data's)"
    assert s.refusal(math.nan) and s.refusal(math.inf)
    assert s.refused_line("model_node", 5.0) == \
        "model_node: parameter gait.speed_m_s:=5.0 refused: must be within [0.49, 1.4] m/s (the data's)"
    p = Spec("horizon_s", 0.1, "", POSITIVE)
    assert p.refusal(0.0) == "must be > 0 s" and p.refusal(1e-9) is None
    assert Spec("margin_deg", 3.0, "", NON_NEGATIVE).refusal(0.0) is None
    assert Spec("priority", 20, "", Rule(low=0, high=99)).refusal(100) == "must be within [0, 99]"


def test_refusal_lists_choices_lengths_checks():
    kp = Spec("kp_Nm_per_rad", [1.0] * 4, "", Rule(low=0.0, length=4))
    assert kp.refusal([1.0, 2.0, 3.0, 4.0]) is None
    assert kp.refusal(array.array("d", [1.0, 2.0, -3.0, 4.0])) == "entry 2 (-3.0) must be >= 0 N m/rad"
    assert kp.refusal([1.0]) == "must have 4 entries, got 1"
    assert kp.allowed() == "each >= 0 N m/rad; 4 entries"
    load = Spec("load", "ground", "", Rule(choices=("suspended", "ground")))
    assert load.refusal("moon") == "must be one of suspended, ground"
    joints = Spec("joints", ["left_hip"], "", Rule(choices=("left_hip", "left_knee")))
    assert joints.refusal(["left_hip", "ankle"]) == "entry 1 ('ankle') must be one of left_hip, left_knee"

    def even(v):
        if v % 2:
            raise ValueError(f"must be even, got {v}")
    assert Spec("n", 2, "", Rule(check=even)).refusal(3) == "must be even, got 3"

