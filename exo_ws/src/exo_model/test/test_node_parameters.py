"""The model node's parameter specs: every key of exo_model.yaml under its own name, described,
its default allowed, and the ranges the same as the model's own checks (one definition)."""
import pytest

from exo_common import param_file
from exo_model import node_parameters as np_, params
from exo_model.gait import speed_range
from exo_model.walk import WalkReference


@pytest.fixture(scope="module")
def specs():
    return {s.name: s for s in np_.specs()}


def test_every_key_of_the_file_described_and_its_default_allowed(specs):
    # the file's keys (params.load adds the joints, which are the contract's: no parameter)
    assert set(specs) == set(param_file.flatten(param_file.load(params.config_path())))
    for s in specs.values():
        assert s.description, s.name
        assert s.refusal(s.default) is None, (s.name, s.refusal(s.default))


def test_settable_at_run_time_only_speed_assist_load(specs):
    assert {n for n, s in specs.items() if not s.read_only} == {"gait.speed_m_s", "model_node.assist_ratio",
                                                                 "model_node.load"}


@pytest.fixture(scope="module")
def walk():
    return WalkReference()


@pytest.mark.parametrize("name,setter,values", [
    ("gait.speed_m_s", "set_speed", [0.3, 0.49, 0.8, 1.4, 1.5]),
    ("model_node.assist_ratio", "set_assist", [-0.1, 0.0, 0.5, 1.0, 1.1]),
    ("model_node.load", "set_load", ["suspended", "ground", "ground_paper", "moon"]),
])
def test_the_spec_refuses_what_the_walk_refuses(specs, walk, name, setter, values):
    for v in values:
        try:
            getattr(walk, setter)(v)
            walk_ok = True
        except ValueError:
            walk_ok = False
        assert (specs[name].refusal(v) is None) == walk_ok, (name, v)


def test_speed_range_is_the_cadence_tables(specs):
    lo, hi = speed_range()
    assert (specs["gait.speed_m_s"].rule.low, specs["gait.speed_m_s"].rule.high) == (lo, hi) == (0.49, 1.4)


def test_stream_cross_check():
    ok = {s.name: s.default for s in np_.specs()}   # the file's values, flat as the node holds them
    np_.check(ok)
    with pytest.raises(ValueError, match="2 publish periods"):
        np_.check({**ok, "model_node.horizon_s": 0.03})
