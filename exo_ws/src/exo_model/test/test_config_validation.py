"""exo_model.yaml refused at start: one line naming the file, the key, the value and what is
allowed, for each mistake of the table (node_parameters.check_file: the model node's and the
controller's checks, which run before the control process's bus starts)."""
import copy

import pytest
import yaml

from exo_common import param_file
from exo_model import node_parameters, params


def write_edited(tmp_path, **change):
    """The package's file with ``change`` ('knee_linkage.l_AF_m' style keys) applied, as a new file."""
    doc = {"/**": {"ros__parameters": copy.deepcopy(param_file.load(params.config_path()))}}
    flat = param_file.flatten(doc["/**"]["ros__parameters"])
    assert set(change) <= set(flat), set(change) - set(flat)   # a case must edit a real key
    doc["/**"]["ros__parameters"] = param_file.unflatten({**flat, **change})
    path = tmp_path / "exo_model.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


CASES = [   # (what, change, the start of the line after "exo_model.yaml: ")
    ("a negative body mass", {"subject.mass_kg": -70.0}, "subject.mass_kg:=-70.0 refused: must be > 0 kg"),
    ("a link of length zero", {"exo.link_lengths_m.knee_hip": 0.0},
     "exo.link_lengths_m.knee_hip:=0.0 refused: must be > 0 m"),
    ("a negative part mass", {"exo.part_masses_kg.knee_module": -1.1},
     "exo.part_masses_kg.knee_module:=-1.1 refused: must be >= 0 kg"),
    ("a swapped joint range", {"joint_ranges_deg.hip_motion": [100.0, -30.0]},
     "joint_ranges_deg.hip_motion:=[100.0, -30.0] refused: must be [low, high] with low < high"),
    ("a range of one entry", {"joint_ranges_deg.knee_assist": [-68.0]},
     "joint_ranges_deg.knee_assist:=[-68.0] refused: must have 2 entries"),
    ("an assist range beyond the motion range", {"joint_ranges_deg.knee_assist": [-95.0, 0.0]},
     "joint_ranges_deg.knee_assist:=[-95.0, 0.0] refused: must lie within joint_ranges_deg.knee_motion [-90.0, 0.0]"),
    ("a knee crank too short to close the loop", {"knee_linkage.l_AF_m": 0.01},
     "knee_linkage (l_AB_m=0.2, l_BC_m=0.035, l_CD_m=0.015, l_DE_m=-0.025, l_AF_m=0.01, zeta1_deg=-38) refused "
     "over joint_ranges_deg.knee_motion [-90.0, 0.0]: the loop does not close at knee"),
    ("a knee crank so long the map turns back", {"knee_linkage.l_AF_m": 0.3}, "knee_linkage (l_AB_m=0.2"),
    ("a knee geometry through a dead point", {"knee_linkage.l_DE_m": 0.0}, "knee_linkage (l_AB_m=0.2"),
    ("a knee motion range beyond the maps' domain", {"joint_ranges_deg.knee_motion": [-120.0, 0.0]},
     "joint_ranges_deg.knee_motion:=[-120.0, 0.0] refused: must lie within the knee maps' domain [-105, 10] deg"),
    ("a negative gear centre distance", {"knee_linkage.l_BC_m": -0.035}, "knee_linkage.l_BC_m:=-0.035 refused"),
    ("a reference rate above 50 Hz", {"model_node.publish_rate_hz": 100.0},
     "model_node.publish_rate_hz:=100.0 refused: must be within (0, 50] Hz"),
    ("a horizon under two publish periods", {"model_node.horizon_s": 0.03}, "horizon"),
    ("a speed the gait data does not cover", {"gait.speed_m_s": 5.0}, "gait.speed_m_s:=5.0 refused: must be within"),
    ("no harmonics", {"gait.harmonics": 0}, "gait.harmonics:=0 refused: must be >= 1"),
]


@pytest.mark.parametrize("what,change,line", CASES, ids=[c[0] for c in CASES])
def test_a_bad_file_is_refused_in_one_line(tmp_path, what, change, line):
    with pytest.raises(ValueError) as exc:
        node_parameters.check_file(write_edited(tmp_path, **change))
    text = str(exc.value)
    assert "\n" not in text
    assert text.startswith("exo_model.yaml: "), text
    assert line in text, text


@pytest.mark.parametrize("change,why", [
    ({"knee_linkage.l_AF_m": 0.3}, "turns back at knee -60.5 deg"),
    ({"knee_linkage.l_DE_m": 0.0}, "transmission angle is 170 deg at knee 0.0 deg, within 20 deg of a dead point")])
def test_the_knee_refusal_says_what_is_wrong(tmp_path, change, why):
    with pytest.raises(ValueError, match=why):
        node_parameters.check_file(write_edited(tmp_path, **change))


def test_the_packages_file_passes():
    node_parameters.check_file()
