"""launch/exo.launch.py run against stand-ins of launch's and launch_ros's classes (no launch on
this machine): what it declares and, for argument sets as a user types them, the environment and
the Node actions it returns -- each the process exo_bringup.launch_args gives, with its package's
parameter files from share/<pkg>/config and the graph profile's values over them."""
import importlib.util
import sys
import types
from pathlib import Path

import pytest

from exo_bringup import launch_args
from exo_common import contract

LAUNCH_FILE = Path(__file__).resolve().parents[1] / "exo_ws/src/exo_bringup/launch/exo.launch.py"


class Action:
    """A stand-in action: keeps what it was made with."""

    def __init__(self, *args, **kw):
        self.args, self.kw = args, kw


class LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context[self.name]


@pytest.fixture
def launch_file(monkeypatch):
    stand_ins = {"launch": {"LaunchDescription": lambda actions: list(actions)},
                 "launch.actions": {"DeclareLaunchArgument": Action, "OpaqueFunction": Action,
                                    "SetEnvironmentVariable": Action},
                 "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
                 "launch_ros.actions": {"Node": Action},
                 "ament_index_python.packages": {"get_package_share_directory": lambda pkg: f"/opt/share/{pkg}"}}
    for name, attrs in stand_ins.items():
        monkeypatch.setitem(sys.modules, name, types.SimpleNamespace(**attrs))
    spec = importlib.util.spec_from_file_location("exo_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run(module, **given):
    """The declared arguments' names, and the actions for ``given`` (the rest at their defaults)."""
    actions = module.generate_launch_description()
    declared = {a.args[0]: a.kw["default_value"] for a in actions if "default_value" in a.kw}
    opaque = [a for a in actions if "function" in a.kw]
    assert len(opaque) == 1
    return declared, opaque[0].kw["function"]({**declared, **given})


def test_it_declares_every_argument_with_its_default(launch_file):
    declared, _ = run(launch_file)
    assert declared == {k: d for k, (d, _) in launch_args.ARGUMENTS.items()}


@pytest.mark.parametrize("given", [{}, {"emulate": "True"}, {"emulate": "1", "enable_on_start": "true"},
                                   {"record": "false", "panel": "0", "profile": "simulation"}])
def test_its_actions_are_the_described_graph(launch_file, given):
    _, actions = run(launch_file, **given)
    a = launch_args.parse({**{k: d for k, (d, _) in launch_args.ARGUMENTS.items()}, **given})
    env = {x.args[0]: x.args[1] for x in actions if not x.kw}
    assert env == launch_args.environment(a)
    nodes = [x.kw for x in actions if x.kw]
    want = launch_args.processes(a)
    assert [(n["package"], n["executable"]) for n in nodes] == [(p.package, p.executable) for p in want.values()]
    for n, p in zip(nodes, want.values()):
        assert n["namespace"] == contract.NAMESPACE and "name" not in n   # no process-wide __node remap
        assert n["parameters"] == [*(f"/opt/share/{pkg}/config/{f}" for pkg, f in p.files), p.parameters]


def test_a_bad_argument_ends_the_launch_in_one_line(launch_file):
    with pytest.raises(ValueError, match="launch argument emulate:='maybe': give true or false"):
        run(launch_file, emulate="maybe")
