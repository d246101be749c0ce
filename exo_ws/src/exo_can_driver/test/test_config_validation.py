"""can_driver.yaml and its EDS refused before anything is sent on the bus: one line naming the
file, the key, the value and what is allowed, for each mistake of the tables (config.from_dict,
which both the library's load and the nodes use)."""
import copy
import re

import pytest

from exo_can_driver import config


def edited(**change):
    """The package's file with ``change`` applied: 'modules.node_ids' style keys into the nesting."""
    p = copy.deepcopy(config.raw())
    for key, value in change.items():
        *parents, leaf = key.split(".")
        d = p
        for k in parents:
            d = d[k]
        d[leaf] = value
    return p


CASES = [   # (what, change, the line's start after "can_driver.yaml: ")
    ("a node id twice on a bus", {"modules.node_ids": [1, 1, 3, 4]},
     "modules.node_ids:=[1, 1, 3, 4] refused: node id 1 twice on bus vcan0: each module on a bus needs its own id (1-127)"),
    ("a node id beyond 127", {"modules.node_ids": [1, 2, 3, 128]},
     "modules.node_ids:=[1, 2, 3, 128] refused: entry 3 (128) must be within [1, 127] (CANopen node ids)"),
    ("node id 0 (NMT broadcast)", {"modules.node_ids": [0, 2, 3, 4]},
     "modules.node_ids:=[0, 2, 3, 4] refused: entry 0 (0) must be within [1, 127]"),
    ("the host's id on a module", {"host_node_id": 3},
     "host_node_id:=3 refused: module right_hip_motor on bus vcan0 has that id too"),
    ("a negative torque limit", {"modules.max_torque_Nm": [-10.0, 45.0, 45.0, 45.0]},
     "modules.max_torque_Nm:=[-10.0, 45.0, 45.0, 45.0] refused: entry 0 (-10.0) must be > 0 N m"),
    ("a rate the bus cannot carry", {"sync_period_s": 0.0001},
     "bus vcan0: 4 modules at 10000 Hz need"),
    ("a timeout of zero", {"feedback_timeout_s": 0.0}, "feedback_timeout_s:=0.0 refused: must be > 0 s"),
    ("an unknown mode", {"mode": "PV"}, "mode:='PV' refused: must be one of"),
    ("a module missing from a list", {"modules.gear_ratio": [51.0, 51.0, 51.0]}, None),
    ("a bus index beyond the channels", {"modules.bus": [0, 0, 1, 1]}, None),
]


@pytest.mark.parametrize("what,change,line", CASES, ids=[c[0] for c in CASES])
def test_a_bad_file_is_refused_in_one_line(what, change, line):
    p = edited(**change)
    with pytest.raises(ValueError) as exc:
        config.from_dict(p, "can_driver.yaml")
    text = str(exc.value)
    assert "\n" not in text
    if line is not None:
        assert text.startswith("can_driver.yaml: " + line), text
    else:   # checks that existed before, by list: their own wording
        assert "modules." in text, text


def test_the_packages_file_passes():
    assert len(config.from_dict(config.raw(), "can_driver.yaml").modules) == 4


def with_eds(tmp_path, eds) -> dict:
    """The package's file with every module's drive profile the exo module's on the EDS at ``eds``."""
    prof = tmp_path / "vendor_drive.yaml"
    text = (config.config_path("drives") / "exo_module.yaml").read_text()
    prof.write_text(re.sub(r"^eds_file: .*$", f"eds_file: {eds}", text, flags=re.M))
    return edited(**{"modules.profile": [str(prof)] * 4})


def edited_eds(tmp_path, section: str, key: str, value: str | None):
    """The package's EDS with ``key`` of ``[section]`` set to ``value`` (None: the section removed)."""
    text = config.config_path("exo_module.eds").read_text()
    head = re.search(rf"^\[{section}\]\n(?:(?!\[).*\n)*", text, re.M)
    assert head, section
    body = "" if value is None else re.sub(rf"^{key}=.*$", f"{key}={value}", head.group(0), flags=re.M)
    path = tmp_path / "vendor.eds"
    path.write_text(text[:head.start()] + body + text[head.end():])
    return path


EDS_CASES = [   # (what, section, key, value, the line after "vendor.eds: ")
    ("TPDO1 over 64 bits (0x6044 as INTEGER32)", "6044", "DataType", "0x0004",
     "TPDO1 maps 0x6041 (16) + 0x6064 (32) + 0x6044 (32) = 80 bits, refused: a PDO carries at most 64 bits"),
    ("an object the EDS does not let map", "6071", "PDOMapping", "0",
     "0x6071 (Target torque) refused for RPDO1: the EDS says PDOMapping=0"),
    ("an object the EDS lacks", "603F", None, None, "TPDO2 needs object 0x603F as a variable; the EDS has no such object"),
]


@pytest.mark.parametrize("what,section,key,value,line", EDS_CASES, ids=[c[0] for c in EDS_CASES])
def test_a_bad_eds_is_refused_in_one_line(tmp_path, what, section, key, value, line):
    path = edited_eds(tmp_path, section, key, value)
    with pytest.raises(ValueError) as exc:
        config.from_dict(with_eds(tmp_path, path), "can_driver.yaml")
    assert str(exc.value).startswith("vendor.eds: " + line), str(exc.value)


def test_a_missing_or_unreadable_eds_is_refused(tmp_path):
    with pytest.raises(ValueError, match="eds_file .*nowhere.eds: no such file"):
        config.from_dict(with_eds(tmp_path, tmp_path / "nowhere.eds"), "can_driver.yaml")
    (tmp_path / "junk.eds").write_text("this is not an EDS\n")
    with pytest.raises(ValueError, match="junk.eds: not an EDS canopen can read"):
        config.from_dict(with_eds(tmp_path, tmp_path / "junk.eds"), "can_driver.yaml")
