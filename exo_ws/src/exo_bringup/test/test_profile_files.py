"""The graph profiles (exo_common/config/graph.yaml) against the packages' parameter files: every
override names a parameter its node declares, with the file's type (a float parameter given an
int is refused by rclpy at start-up); the stall-tolerant profiles only lengthen timeouts; and the
model node accepts each profile's reference stream."""
import pytest

from exo_can_driver import config as can_config
from exo_can_driver.config import check_rate
from exo_common import profile
from exo_control import params as control_params
from exo_model import params as model_params
from exo_model.reference_stream import check_stream_parameters

# the parameters a node declares, per parameter file of graph.yaml (as each node declares them:
# can_driver.yaml, exo_control.yaml and exo_model.yaml flattened; the joints are the contract's)
DECLARED = {"can_driver": can_config.flatten(can_config.raw()), "exo_control": control_params.load(),
            "exo_model": {k: v for k, v in can_config.flatten(model_params.load()).items() if k != "joints"}}
# the overrides that are a tolerance (a stall of this length is not a fault): only ever longer
TOLERANCES = ("feedback_timeout_s", "module_timeout_s", "heartbeat_timeout_s", "command_timeout_s",
              "stale_command_s", "reference_timeout_s", "state_timeout_s", "model_node.horizon_s")


def kind(v):
    return (list, tuple(kind(x) for x in v)) if isinstance(v, list) else type(v)


def test_declared_covers_the_profiles_files():
    assert set(DECLARED) == set(profile.PARAMETER_FILES)


@pytest.mark.parametrize("name", profile.names())
def test_every_override_is_a_declared_parameter_of_the_files_type(name):
    p = profile.load(name)
    for f, values in p.overrides.items():
        for k, v in values.items():
            assert k in DECLARED[f], f"{name}: {k} is not a parameter of {f}"
            assert kind(v) == kind(DECLARED[f][k]), (name, k, v, DECLARED[f][k])
    assert "sync_period_s" in DECLARED[profile.RATE_FILE]


def test_every_tolerance_override_is_a_tolerance_of_the_files():
    for f, values in DECLARED.items():
        for k in TOLERANCES:
            if k in values:
                assert isinstance(values[k], float), (f, k)


@pytest.mark.parametrize("longer,shorter", [("simulation", "realtime"), ("guest", "simulation")])
def test_stall_tolerant_profiles_only_lengthen_timeouts(longer, shorter):
    for process in profile.PROCESS_FILES:
        a = {**file_values(process), **profile.load(longer).parameters(process)}
        b = {**file_values(process), **profile.load(shorter).parameters(process)}
        for k in TOLERANCES:
            if k in a:
                assert a[k] >= b[k], (process, k, a[k], b[k])


def file_values(process):
    out = {}
    for f in profile.PROCESS_FILES[process]:
        out.update(DECLARED[f])
    return out


@pytest.mark.parametrize("name", profile.names())
def test_the_model_node_accepts_each_profiles_stream(name):
    mp = {**DECLARED["exo_model"], **profile.load(name).parameters("model_node")}
    check_stream_parameters(*(mp[f"model_node.{k}"] for k in ("publish_rate_hz", "horizon_s", "point_period_s",
                                                              "step_s")))


@pytest.mark.parametrize("name", profile.names())
@pytest.mark.parametrize("cpus", [1, 64])
def test_the_driver_accepts_each_profiles_rate(name, cpus):
    """The driver refuses a rate its bus cannot carry (config.check_rate, the parameter file's one bus)."""
    rate = profile.load(name).rate_hz(cpus=cpus)
    check_rate(can_config.load(**({"sync_period_s": 1.0 / rate} if rate else {})))
