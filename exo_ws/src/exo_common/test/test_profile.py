"""The graph profile (exo_common.profile): what each process of the graph gets, by profile name.
The cross-check against the packages' parameter files is exo_bringup's test_profile_files.py."""
import pytest

from exo_common import profile


def params(name, process, **kw):
    return profile.load(name).parameters(process, **kw)


def test_the_three_profiles():
    assert profile.names() == ("realtime", "simulation", "guest")


def test_realtime_is_the_parameter_files_as_they_are():
    p = profile.load("realtime")
    assert p.rate_hz(cpus=1) is None and p.rate_hz(cpus=64) is None
    for process in profile.PROCESS_FILES:
        assert p.parameters(process) == {} and p.ros_args(process) == []


def test_simulation_rate_is_the_files_with_enough_cores_else_reduced():
    p = profile.load("simulation")
    assert p.rate_hz(cpus=p.full_rate_min_cpus) is None
    assert p.rate_hz(cpus=p.full_rate_min_cpus - 1) == p.reduced_rate_hz == 250.0


def test_the_rate_goes_to_the_processes_that_read_the_drivers_file():
    p = profile.load("guest")
    for process in ("control_process", "can_driver_node", "module_emulator"):
        assert p.parameters(process)["sync_period_s"] == pytest.approx(1 / 50.0)
        assert p.parameters(process, rate_hz=400.0)["sync_period_s"] == pytest.approx(1 / 400.0)
    assert "sync_period_s" not in p.parameters("model_node")


def test_no_rate_argument_at_the_files_rate():
    """The parameter file's rate is not repeated on the command line (realtime = no overrides)."""
    p = profile.load("simulation")
    if p.rate_hz() is None:
        assert "sync_period_s" not in p.parameters("control_process")
    assert "sync_period_s:=0.001" in " ".join(p.ros_args("control_process", rate_hz=1000.0))


def test_the_control_process_gets_the_driver_and_controller_sets():
    got = params("simulation", "control_process", rate_hz=500.0)
    assert got["feedback_timeout_s"] == 0.5 and got["reference_timeout_s"] == 0.4
    assert "model_node.horizon_s" not in got and "horizon_s" not in got   # the model's
    assert params("simulation", "model_node") == {}   # the file's horizon (the guest's: its dotted ROS name)
    assert "reference_timeout_s" not in params("simulation", "module_emulator")


def test_guest_is_the_simulation_with_its_own_values_over_it():
    sim, guest = (params(n, "control_process") for n in ("simulation", "guest"))
    assert guest["stale_command_s"] == sim["stale_command_s"] == 0.03   # the base's
    assert guest["heartbeat_timeout_s"] == 2.0 > sim["heartbeat_timeout_s"]    # its own wins
    assert guest["realtime.priority"] == 0
    assert params("guest", "model_node") == {"model_node.horizon_s": 1.5, "model_node.publish_rate_hz": 5.0,
                                             "model_node.point_period_s": 0.04, "model_node.loop_priority": 0}


def test_the_start_allowance_is_the_documents_unless_a_profile_gives_its_own(monkeypatch):
    doc = {"machine_rate": {"full_rate_min_cpus": 4, "reduced_rate_hz": 250.0}, "start_timeout_s": 60.0,
           "profiles": {"a": {"rate": "file"}, "b": {"base": "a", "rate": 50.0, "start_timeout_s": 240.0},
                        "c": {"base": "b"}}}
    monkeypatch.setattr(profile, "_document", lambda: doc)
    assert [profile.load(n).start_timeout_s for n in "abc"] == [60.0, 240.0, 240.0]
    assert profile.load("c").overrides == {}   # not taken for a parameter file


def test_only_keeps_the_named_parameters():
    assert params("guest", "can_driver_node", only=("realtime.priority", "absent")) == {"realtime.priority": 0}


def test_ros_args_are_ros_parameter_text():
    guest = profile.load("guest")
    args = guest.ros_args("control_process")
    assert args[::2] == ["-p"] * (len(args) // 2)
    kp = guest.overrides["exo_control"]["kp_Nm_per_rad"]   # the profile's list, as ROS list text
    assert f"kp_Nm_per_rad:=[{', '.join(str(float(v)) for v in kp)}]" in args and "realtime.priority:=0" in args
    assert profile.ros_args({"a": True, "b": [1, 2], "c": "x"}) == ["-p", "a:=true", "-p", "b:=[1, 2]", "-p", "c:=x"]


def test_mistakes_say_what_to_choose():
    with pytest.raises(ValueError, match="choose one of: realtime, simulation, guest"):
        profile.load("fast")
    with pytest.raises(ValueError, match="the graph's: control_process"):
        profile.load("simulation").parameters("controller")


def test_a_broken_profile_file_is_refused(monkeypatch):
    doc = {"machine_rate": {"full_rate_min_cpus": 4, "reduced_rate_hz": 250.0}, "start_timeout_s": 60.0,
           "profiles": {"a": {"base": "b", "rate": "file"}, "b": {"base": "a"},
                        "c": {"rate": "file", "can_drive": {"x": 1}}}}
    monkeypatch.setattr(profile, "_document", lambda: doc)
    with pytest.raises(ValueError, match="bases loop"):
        profile.load("a")
    with pytest.raises(ValueError, match="'can_drive' is no parameter file"):
        profile.load("c")
