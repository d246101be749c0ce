"""can_driver.yaml refused before anything is sent on the bus: one line naming the file, the key,
the value and what is allowed, for each mistake of the table (config.from_dict, which both the
library's load and the nodes use)."""
import copy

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
