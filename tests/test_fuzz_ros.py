"""Fuzzed ROS inputs on real nodes (Hypothesis, bounded; ``EXO_FUZZ_EXAMPLES`` as the unit-level
fuzzers, default 60): parameter sets of random names, types and values on the model node through
its SetParameters service, as ``ros2 param set`` sends them; and service calls of the controller,
the model node and the CAN driver in random order and in bursts on the walking graph.

Properties: every parameter set is accepted exactly when the parameter's spec allows the value
(its type, its rule, settable at run time), with a reason when refused and the old value kept, and
an accepted value reaches the walk; every service call is answered, the controller ends in a
defined state named on /diagnostics, the modules' torque is zero unless it is STANDING or WALKING,
and the graph walks again after reset, recover and start."""
import os
import signal
import subprocess
import threading
import time

import pytest
import rclpy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import SetBool, Trigger

from exo_bringup.bringup import BIN
from exo_common import contract
from exo_model import node_parameters
from param_client import ParameterClient
from rig import wait, walking_graph, zero_torque_after

EXAMPLES = int(os.environ.get("EXO_FUZZ_EXAMPLES", "60"))
DOMAIN = 101 + os.getpid() % 5           # the parameter fuzz (101-105)
GRAPH_DOMAIN = 106 + os.getpid() % 5     # the service bursts' walking graph (106-110)
SPECS = {s.name: s for s in node_parameters.specs()}

scalar = st.one_of(st.booleans(), st.integers(-2**63, 2**63 - 1), st.floats(allow_nan=True, allow_infinity=True),
                   st.floats(0.0, 2.0), st.text(max_size=20), st.sampled_from(["suspended", "ground", "moon", ""]))
value = st.one_of(scalar, scalar, st.lists(st.floats(-200.0, 200.0), min_size=1, max_size=5),
                  st.lists(st.integers(-10, 10), min_size=1, max_size=5), st.lists(st.text(max_size=5), min_size=1, max_size=3))
name = st.one_of(st.sampled_from(sorted(SPECS)),
                 st.sampled_from(["speed_m_s", "gait.speed", "model_node.unknown", "use_sim_time"]))
# the settable ones, around and beyond their ranges
near = st.one_of(st.tuples(st.just(node_parameters.SPEED), st.floats(0.3, 1.6)),
                 st.tuples(st.just(node_parameters.ASSIST), st.floats(-0.2, 1.2)),
                 st.tuples(st.just(node_parameters.LOAD), st.sampled_from(["suspended", "ground", "ground_paper", "moon"])))
sets = st.one_of(st.tuples(name, value), near, near)


def same_type(v, default) -> bool:
    if isinstance(default, bool) or isinstance(v, bool):
        return isinstance(v, bool) and isinstance(default, bool)
    if isinstance(default, list):
        return isinstance(v, list) and bool(v) and all(same_type(x, default[0]) for x in v)
    return type(v) is type(default)


@pytest.fixture(scope="module")
def model_node():
    from exo_model.model_node import ModelNode
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    node_ctx, client_ctx = rclpy.Context(), rclpy.Context()
    rclpy.init(args=["--ros-args", "-p", "model_node.loop_priority:=0"], context=node_ctx, domain_id=DOMAIN)
    rclpy.init(context=client_ctx, domain_id=DOMAIN)
    node = ModelNode(context=node_ctx)
    node_ex = SingleThreadedExecutor(context=node_ctx)
    node_ex.add_node(node)
    spinner = threading.Thread(target=node_ex.spin, daemon=True)
    spinner.start()
    client = rclpy.create_node("fuzz_client", context=client_ctx)
    ex = SingleThreadedExecutor(context=client_ctx)
    ex.add_node(client)
    yield node, ParameterClient(client, ex, contract.MODEL_NODE)
    ex.shutdown()
    client.destroy_node()
    node_ex.shutdown()
    node.destroy_node()
    for ctx in (client_ctx, node_ctx):
        rclpy.shutdown(context=ctx)
    spinner.join(timeout=5)


def test_model_node_parameter_sets_fuzzed(model_node):
    node, pc = model_node
    count = {"accepted": 0, "refused": 0}

    @settings(max_examples=EXAMPLES, deadline=None, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(sets)
    def one(nv):
        n, v = nv
        spec = SPECS.get(n)
        before = pc.get(n) if spec is not None else None
        ok, why = pc.set(n, v)
        allowed = (spec is not None and spec.rule.settable and same_type(v, spec.default)
                   and spec.refusal(v) is None) or (n == "use_sim_time" and v is False)
        assert ok == allowed, (n, v, ok, why)
        if ok and n == "use_sim_time":   # rclpy's own: only its present false is taken
            count["accepted"] += 1
        elif ok:
            count["accepted"] += 1
            assert pc.get(n) == v
            pending = {node_parameters.SPEED: "_pending_speed", node_parameters.ASSIST: "_pending_assist",
                       node_parameters.LOAD: "_pending_load"}[n]
            assert getattr(node.walk, pending) == v   # handed to the walk for its next stride
        else:
            count["refused"] += 1
            assert why, (n, v)
            if spec is not None:
                assert pc.get(n) == before

    one()
    print(f"fuzz: {EXAMPLES} parameter sets on the model node: {count['accepted']} accepted, "
          f"{count['refused']} refused")
    assert count["accepted"] and count["refused"]


# ---------------------------------------------------------------------------------------------- the control process

@pytest.fixture(scope="module")
def control_process(tmp_path_factory):
    """The control process (CAN driver + controller, emulated modules on a virtual bus, not
    enabled) and a client node, in this module's parameter domain."""
    env = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    argv = [str(BIN / "control_process"), "--ros-args", "-p", "interface:=virtual", "-p", "channels:=[fuzz_ros]",
            "-p", "emulate_modules:=true", "-p", "realtime.priority:=0", "-p", "realtime.process_priority:=0",
            "-p", "realtime.mlockall:=false"]
    with open(tmp_path_factory.mktemp("control") / "control_process.log", "w") as log:
        proc = subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    client = rclpy.create_node("fuzz_control_client", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(client)
    yield proc, client, ex
    ex.shutdown()
    client.destroy_node()
    rclpy.shutdown(context=ctx)
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()


@pytest.mark.parametrize("target", [contract.CAN_DRIVER, contract.CONTROLLER])
def test_control_process_parameter_sets_fuzzed(control_process, target):
    """The driver's and the controller's parameters as ``ros2 param describe`` gives them: a
    read-only one (all of them but rclpy's use_sim_time) is refused whatever the value, with a
    reason; an unknown name is refused; the process lives on."""
    proc, client, ex = control_process
    pc = ParameterClient(client, ex, target)
    declared = [n for n in pc.names() if not n.startswith("qos_overrides.")]
    read_only = {n: d.read_only for n, d in pc.describe(declared).items()}
    count = {"accepted": 0, "refused": 0}

    @settings(max_examples=max(20, EXAMPLES // 2), deadline=None, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(st.one_of(st.sampled_from(sorted(declared)), st.sampled_from(["bitrate_", "kp", "emulate"])), value)
    def one(n, v):
        before = pc.get(n) if n in read_only else None
        ok, why = pc.set(n, v)
        if n not in read_only or read_only[n]:
            assert not ok and why, (n, v, why)
            if n in read_only:
                assert pc.get(n) == before
        elif n == "use_sim_time":
            assert ok == (v is False), (n, v, why)
        count["accepted" if ok else "refused"] += 1
        assert proc.poll() is None, f"the control process died (exit {proc.returncode})"

    one()
    print(f"fuzz: parameter sets on {target}: {count['accepted']} accepted, {count['refused']} refused")
    assert count["refused"]


# ---------------------------------------------------------------------------------------------- service bursts
CALLS = {   # what a person or a tool may call, relative to the graph's namespace
    "enable": (SetBool, contract.ENABLE, True), "disable": (SetBool, contract.ENABLE, False),
    "estop": (Trigger, contract.ESTOP, None), "reset": (Trigger, contract.RESET, None),
    "recover": (Trigger, contract.RECOVER, None),
    **{f"model {s}": (Trigger, contract.private(contract.MODEL_NODE, s), None) for s in contract.MODEL_SERVICES},
    **{f"driver {s}": (Trigger, contract.private(contract.CAN_DRIVER, s), None) for s in contract.DRIVER_SERVICES},
}
BURST_EXAMPLES = max(3, EXAMPLES // 20)
ANSWER_S = 20.0   # a driver init or recover walks every module through CiA 402: seconds


def request(srv, data):
    return SetBool.Request(data=data) if srv is SetBool else Trigger.Request()


def restore(p):
    """Back to walking the way a person would: driver enable, controller reset, /exo/recover,
    model start. Returns the answers (for the failure message)."""
    said = []
    for key in ("driver enable", "reset", "recover", "model start"):
        srv, name, data = CALLS[key]
        r = p.call(srv, name, request(srv, data), timeout=ANSWER_S)
        said.append(f"{key}: {r.success} {r.message}")
    return said


def test_service_calls_in_random_order_and_bursts(tmp_path, fault_record):
    with walking_graph(tmp_path / "logs", GRAPH_DOMAIN) as (graph, p):
        clients = {k: p.node.create_client(srv, name) for k, (srv, name, _) in CALLS.items()}
        for k, c in clients.items():
            assert c.wait_for_service(timeout_sec=10), k
        seen = {"bursts": 0, "calls": 0, "states": set()}

        @settings(max_examples=BURST_EXAMPLES, deadline=None, database=None,
                  suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
        @given(st.lists(st.sampled_from(sorted(CALLS)), min_size=3, max_size=12))
        def burst(keys):
            t0 = time.time()
            futures = [(k, clients[k].call_async(request(CALLS[k][0], CALLS[k][2]))) for k in keys]   # all at once
            for k, f in futures:
                assert wait_done(f, ANSWER_S), f"{k} not answered within {ANSWER_S} s (burst {keys})"
                assert f.result().message or f.result().success, (k, f.result())
            time.sleep(1.0)
            state = p.controller()
            assert state in ("DISABLED", "STANDING", "WALKING", "FAULT", "ESTOP"), state
            seen["states"].add(state)
            if state not in ("STANDING", "WALKING"):
                zero_torque_after(p, t0, timeout=5.0)
            said = restore(p)
            try:
                wait(lambda: p.controller() == "WALKING", 15, "WALKING after reset, recover and start")
            except AssertionError as exc:
                raise AssertionError(f"{exc} after the burst {keys}: {said}; controller: "
                                     f"{p.diag[contract.CONTROLLER_STATUS].message}") from None
            seen["bursts"] += 1
            seen["calls"] += len(keys)

        burst()
    print(f"fuzz: {seen['bursts']} bursts, {seen['calls']} service calls; states after them: {sorted(seen['states'])}")
    fault_record("bad input", "service calls in random order and bursts (controller, model node, CAN driver)",
                 f"{seen['bursts']} bursts of 3-12 calls at once", "every call answered; a defined state "
                 "(zero torque unless STANDING/WALKING); walking again after reset, recover, start",
                 calls=seen["calls"], states_after="/".join(sorted(seen["states"])))


def wait_done(future, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while not future.done() and time.monotonic() < end:
        time.sleep(0.01)
    return future.done()
