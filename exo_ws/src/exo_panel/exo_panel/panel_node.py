"""ROS 2 shell of the operator panel: ``ros2 run exo_panel exo_panel --ros-args -r __ns:=/exo``.

Parameters (config/exo_panel.yaml, read at start): ``host``, ``port``, ``token_file``,
``live_rate_hz``, ``status_stale_s``, ``service_timeout_s``.

Wiring: /diagnostics and gait_state into view.PanelView (this node's executor); reference and
joint_states on a wait-set thread of their own (exo_common.ros_io.FastSubscriptions: the joint
states come at the cycle rate); the web server (api.make_app) in an asyncio loop on a third
thread. The API's actions are the graph's services, called from that loop without blocking it:

    enable / disable     the controller's ``enable`` (SetBool)
    estop                the controller's ``estop``; if the controller does not answer, the CAN
                         driver's ``can_driver/halt`` (quick stop of every module); then
                         ``model_node/stop``, so that a reset and enable stand, not walk on
    reset / recover      the controller's ``reset`` / ``recover``
    start / stop         ``model_node/start`` / ``model_node/stop`` (at a stride boundary); start
                         only while the controller is STANDING or WALKING (409 otherwise)
    speed / assist       ``model_node``'s ``gait.speed_m_s`` / ``model_node.assist_ratio``
                         (set_parameters), the range as the model node describes it (422 outside)
    record               ``recorder/start`` (after ``recorder``'s ``next_bag`` := name) /
                         ``recorder/stop``

Each POST is published on ``operator_events`` (diagnostic_msgs/DiagnosticArray, one status named
contract.OPERATOR_EVENT_STATUS; header.stamp = when; values who, action, value, accepted, http_status,
reason), so it lands in the bag. The panel changes the graph through nothing else.
"""
from __future__ import annotations

import asyncio
import math
import time
from pathlib import Path

from aiohttp import web
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, SetParameters
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

from exo_common import contract, diagnostics, os_thread
from exo_common.param_spec import POSITIVE, Rule, specs_from_file
from exo_common.parameters import NodeParameters
from exo_common.ros_io import FastSubscriptions, diagnostic_status, run, stamp_msg
from exo_control.safety import ESTOP, FAULT, STANDING, WALKING
from exo_control.trajectory import chunk_from_msg

from . import access
from .api import Actions, Event, Invalid, Refused, Unavailable, make_app
from .files import web_roots
from .view import PanelView

CONFIG = Path(__file__).parent / "config" / "exo_panel.yaml"
RULES = {"port": Rule(low=1, high=65535), "live_rate_hz": Rule(low=20.0, high=100.0, note="the plots need >= 20 Hz"),
         "status_stale_s": POSITIVE, "service_timeout_s": POSITIVE}
WALK_STATES = (STANDING, WALKING)
REFERENCE_EVERY_S = 0.1   # s between two reference chunks taken for the plots
SPEED, ASSIST = "gait.speed_m_s", "model_node.assist_ratio"   # the model node's (exo_model.node_parameters)


def _stamp(s) -> float:
    return s.sec + s.nanosec * 1e-9


class GraphActions(Actions):
    """The API's actions as the graph's services (see the module docstring)."""

    def __init__(self, node: "PanelNode"):
        self.node = node
        n = node
        self.enable_cli = n.create_client(SetBool, contract.ENABLE)
        self.trigger = {k: n.create_client(Trigger, name) for k, name in (
            ("estop", contract.ESTOP), ("reset", contract.RESET), ("recover", contract.RECOVER),
            ("start", contract.private(contract.MODEL_NODE, "start")),
            ("stop", contract.private(contract.MODEL_NODE, "stop")),
            ("halt", contract.private(contract.CAN_DRIVER, "halt")),
            ("record_start", contract.private(contract.RECORDER, "start")),
            ("record_stop", contract.private(contract.RECORDER, "stop")))}
        self.model_set = n.create_client(SetParameters, contract.private(contract.MODEL_NODE, "set_parameters"))
        self.model_describe = n.create_client(DescribeParameters,
                                              contract.private(contract.MODEL_NODE, "describe_parameters"))
        self.recorder_set = n.create_client(SetParameters, contract.private(contract.RECORDER, "set_parameters"))
        self._ranges: dict[str, tuple[float, float]] = {}

    async def _call(self, client, request, what: str):
        if not client.service_is_ready():
            raise Unavailable(f"{what}: {client.srv_name} is not available (is that node running?)")
        loop = asyncio.get_running_loop()
        done = loop.create_future()

        def transfer(f):
            if not done.done():
                exc = f.exception()
                done.set_exception(exc) if exc is not None else done.set_result(f.result())

        client.call_async(request).add_done_callback(lambda f: loop.call_soon_threadsafe(transfer, f))
        try:
            return await asyncio.wait_for(done, self.node.service_timeout_s)
        except asyncio.TimeoutError:
            raise Unavailable(f"{what}: {client.srv_name} did not answer within {self.node.service_timeout_s:g} s") from None

    async def _trigger(self, key: str, what: str) -> str:
        r = await self._call(self.trigger[key], Trigger.Request(), what)
        if not r.success:
            raise Refused(r.message)
        return r.message

    async def action(self, name: str) -> str:
        if name in ("enable", "disable"):
            r = await self._call(self.enable_cli, SetBool.Request(data=name == "enable"), name)
            if not r.success:
                raise Refused(r.message)
            return r.message
        if name == "estop":
            try:
                msg = await self._trigger("estop", "E-STOP")
            except Unavailable as exc:   # the controller is gone: the driver quick-stops the modules itself
                msg = await self._trigger("halt", "E-STOP (the controller did not answer)")
                msg = f"{exc}; the CAN driver quick-stopped the modules: {msg}"
            try:   # and the gait ends, so that a reset and enable stand instead of walking on
                await self._trigger("stop", "stop walking after E-STOP")
            except (Refused, Unavailable) as exc:
                msg += f"; the model's walk was not stopped: {exc}"
            return msg
        if name == "start":
            state = self.node.view.status()["controller_state"]
            if state not in WALK_STATES:
                raise Refused(f"the controller is {state}: walking starts from STANDING (enable first"
                              + ("; reset first" if state in (FAULT, ESTOP) else "") + ")")
        return await self._trigger(name, name)

    async def _range(self, name: str) -> tuple[float, float]:
        if name not in self._ranges:
            r = await self._call(self.model_describe, DescribeParameters.Request(names=[name]), name)
            fr = r.descriptors[0].floating_point_range if r.descriptors else []
            if not fr:
                raise Unavailable(f"the model node does not describe the range of {name}")
            self._ranges[name] = (fr[0].from_value, fr[0].to_value)
        return self._ranges[name]

    async def set_value(self, name: str, value: float) -> str:
        param, unit = {"speed": (SPEED, " m/s"), "assist": (ASSIST, "")}[name]
        lo, hi = await self._range(param)
        if not lo <= value <= hi:
            raise Invalid(f"{name} {value:g}{unit} is outside the model node's range {lo:g}..{hi:g}{unit}")
        req = SetParameters.Request(parameters=[Parameter(name=param, value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=float(value)))])
        r = await self._call(self.model_set, req, name)
        result = r.results[0]
        if not result.successful:
            raise Invalid(f"{name} {value:g}{unit}: {result.reason}")
        return f"{name} {value:g}{unit} from the next stride boundary"

    async def record(self, on: bool, name: str) -> str:
        if not on:
            return await self._trigger("record_stop", "stop recording")
        req = SetParameters.Request(parameters=[Parameter(name="next_bag", value=ParameterValue(
            type=ParameterType.PARAMETER_STRING, string_value=name))])
        r = await self._call(self.recorder_set, req, "recording name")
        if not r.results[0].successful:
            raise Invalid(f"recording name {name!r}: {r.results[0].reason}")
        return await self._trigger("record_start", "start recording")


class PanelNode(Node):
    def __init__(self):
        super().__init__(contract.PANEL)
        v = NodeParameters(self, specs_from_file(CONFIG, RULES)).values
        self.service_timeout_s = v["service_timeout_s"]
        host, port = v["host"], v["port"]
        token_file = Path(v["token_file"]).expanduser() if v["token_file"] else access.default_token_file()
        try:
            token, created = access.load_or_create_token(token_file)
            web_root, vendor_root = web_roots()
        except (access.AccessError, FileNotFoundError) as exc:
            raise SystemExit(f"exo_panel: {exc}") from None
        self.view = PanelView(stale_after_s=v["status_stale_s"])
        self.events = self.create_publisher(DiagnosticArray, contract.OPERATOR_EVENTS, 50)
        self.actions = GraphActions(self)
        app = make_app(self.view, self.actions, token, reads_need_token=not access.is_loopback(host),
                       web_root=web_root, vendor_root=vendor_root, on_event=self.publish_event,
                       live_rate_hz=v["live_rate_hz"])
        self._loop = asyncio.new_event_loop()
        self._runner = web.AppRunner(app, access_log=None)
        try:
            self._loop.run_until_complete(self._runner.setup())
            self._loop.run_until_complete(web.TCPSite(self._runner, host, port).start())
        except OSError as exc:
            raise SystemExit(f"exo_panel: cannot serve on {host}:{port}: {exc.strerror} "
                             "(another panel running? give -p port:=...)") from None
        # the port is ours: now the threads (a failed start above leaves none behind)
        # every subscription on one wait-set thread: rclpy's executor (the service answers only)
        # took ~30 % of the panel's CPU waking for each gait state and status
        self.io = FastSubscriptions("exo_panel_io", context=self.context, namespace=self.get_namespace())
        self.io.subscribe(DiagnosticArray, contract.DIAGNOSTICS, self.on_diagnostics, QoSProfile(depth=50))
        self.io.subscribe(Float64MultiArray, contract.GAIT_STATE, self.on_gait, QoSProfile(depth=1))
        self.io.subscribe(JointState, contract.JOINT_STATES, self.on_joint_states, QoSProfile(depth=1))
        self.io.subscribe(JointTrajectory, contract.REFERENCE, self.on_reference, QoSProfile(depth=5))
        self._reference_at = 0.0
        self.io.start()
        self._http = os_thread.Thread(target=self._loop.run_forever, name="panel-http", daemon=True)
        self._http.start()
        shown = f"[{host}]" if ":" in host else host
        self.url = f"http://{shown}:{port}/"
        self.get_logger().info(f"operator panel on {self.url} (token file {token_file}"
                               f"{', made now' if created else ''}; "
                               f"{'reads open on loopback' if access.is_loopback(host) else 'every request needs the token'})")

    # ------------------------------------------------------------------ topics in
    def on_diagnostics(self, msg: DiagnosticArray):
        for s in msg.status:
            self.view.on_status(s.name, s.level[0] if isinstance(s.level, bytes) else int(s.level), s.message,
                                {kv.key: kv.value for kv in s.values})

    def on_gait(self, msg: Float64MultiArray):
        try:
            self.view.on_gait(contract.GaitState.from_msg(msg))
        except contract.GaitStateError as exc:
            self.get_logger().warning(f"gait_state ignored: {exc}", throttle_duration_sec=5.0)

    def on_joint_states(self, msg: JointState):
        idx = {n: i for i, n in enumerate(msg.name)}
        try:
            cols = [idx[j] for j in self.view.joints]
        except KeyError:
            return
        pos, eff = msg.position, msg.effort
        self.view.on_joint_states(_stamp(msg.header.stamp), [pos[i] for i in cols],
                                  [eff[i] if len(eff) == len(pos) else math.nan for i in cols])

    def on_reference(self, msg: JointTrajectory):
        # a chunk covers the horizon (0.4 s) ahead: converting one in REFERENCE_EVERY_S is enough to
        # plot the reference at every live frame (the conversion was ~20 % of the panel's CPU at 50 Hz)
        now = time.monotonic()
        if now - self._reference_at < REFERENCE_EVERY_S:
            return
        self._reference_at = now
        try:
            self.view.on_reference(chunk_from_msg(msg, self.view.joints, 0.0, time.time()))
        except ValueError as exc:
            self.get_logger().warning(f"reference not plotted: {exc}", throttle_duration_sec=5.0)

    # ------------------------------------------------------------------ operator events out
    def publish_event(self, e: Event):
        """In the web server's thread: rclpy publishers may be used from any thread."""
        level = diagnostics.OK if e.accepted else diagnostics.WARN
        st = diagnostic_status(contract.OPERATOR_EVENT_STATUS, e.who, level,
                               f"{e.action} {'accepted' if e.accepted else 'refused'}" + (f": {e.reason}" if e.reason else ""),
                               (("who", e.who), ("action", e.action), ("value", e.value),
                                ("accepted", str(e.accepted).lower()), ("http_status", e.status), ("reason", e.reason)))
        self.events.publish(DiagnosticArray(header=Header(stamp=stamp_msg(e.stamp)), status=[st]))

    def destroy_node(self):
        if self._loop.is_running():
            asyncio.run_coroutine_threadsafe(self._runner.cleanup(), self._loop).result(5.0)
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._http.join(5.0)
        self.io.close()
        super().destroy_node()


def main(args=None):
    run(PanelNode, args)


if __name__ == "__main__":
    main()
