"""recorder.yaml refused at start, one line naming the file, the key, the value and what is
allowed (the rules the recorder node declares, bag.RECORDER_RULES, on the file's own values)."""
import copy

import pytest
import yaml

from exo_bringup.bag import RECORDER_RULES
from exo_bringup.recorder_node import CONFIG
from exo_common import param_file
from exo_common.param_spec import check_file

CASES = [   # (what, change, the line after "recorder.yaml: ")
    ("a negative split size", {"max_bag_size": -1}, "max_bag_size:=-1 refused: must be >= 0 (0 = no split)"),
    ("a flush period of zero", {"flush_period_s": 0.0}, "flush_period_s:=0.0 refused: must be > 0 s"),
    ("a topic name ROS refuses", {"topics": ["reference", "motor states"]}, "topics:=['reference', 'motor states'] refused"),
    ("a bag name with a slash", {"next_bag": "../elsewhere"}, "next_bag:='../elsewhere' refused: a bag name is"),
]


@pytest.mark.parametrize("what,change,line", CASES, ids=[c[0] for c in CASES])
def test_a_bad_file_is_refused_in_one_line(tmp_path, what, change, line):
    doc = copy.deepcopy(param_file.load(CONFIG))
    assert set(change) <= set(doc)
    path = tmp_path / "recorder.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": {**doc, **change}}}, sort_keys=False))
    with pytest.raises(ValueError) as exc:
        check_file(path, RECORDER_RULES)
    assert str(exc.value).startswith("recorder.yaml: " + line), str(exc.value)


def test_the_packages_file_passes():
    check_file(CONFIG, RECORDER_RULES)
