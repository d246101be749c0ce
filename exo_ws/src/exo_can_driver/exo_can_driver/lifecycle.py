"""The driver node's ROS 2 lifecycle (managed node): what each state means on the bus, what the
Trigger services do in each, and the node's lifecycle status on /diagnostics (rclpy-free).

States (lifecycle_msgs/State labels) and the bus:

- ``unconfigured``: the buses are closed, nothing is sent; the modules, if powered, sit in their
  own state (a driver that was configured before left them to their watchdogs).
- ``inactive`` (configure done): buses open, every module reset (NMT), booted, configured by SDO
  and started; the SYNC cycle runs, the motor states are read and published; torque off (CiA 402
  READY TO SWITCH ON at most, the cycle sends zero torque to a module not OPERATION ENABLED).
- ``active``: every module without a fault OPERATION ENABLED; the commands (or the composed
  controller's update) reach the motors.

Transitions: configure = boot (open the buses, driver.CanDriver.init); activate = enable;
deactivate = disable (torque off, modules stay configured); cleanup = release (stop the cycle,
close the buses); shutdown (from any state) = disable if active, then release; error processing
(a transition that raised) = halt the modules (quick stop, zero torque), then release.

The Trigger services (the ros2_canopen service interface) follow the state as ``ACTIONS`` says:
~/init, ~/enable and ~/disable drive the configure, activate and deactivate transitions where one
is due (so ``ros2 lifecycle get`` always tells the truth; a second ~/init while inactive is
cleanup + configure: the modules booted again), call the driver's step where the state already
is the one the step keeps (~/enable while active re-enables, e.g. after ~/halt; ~/disable while
inactive), and are refused with a reason otherwise -- as ros2_canopen refuses its services
outside the active state (~/recover needs active: it re-enables the modules).
"""
from __future__ import annotations

from dataclasses import dataclass

from exo_common import diagnostics

UNCONFIGURED, INACTIVE, ACTIVE, FINALIZED = "unconfigured", "inactive", "active", "finalized"
PRIMARY = (UNCONFIGURED, INACTIVE, ACTIVE, FINALIZED)   # the others are transition states ("configuring" ...)

CONFIGURE_HINT = "configure first: ~/init or `ros2 lifecycle set /can_driver configure`"


@dataclass(frozen=True)
class Action:
    """What a Trigger service does in a state: the lifecycle ``transitions`` to trigger (labels, in
    order), else the driver's own step (``call``, state unchanged), else refused for ``reason``."""
    transitions: tuple[str, ...] = ()
    call: bool = False
    reason: str = ""


CALL = Action(call=True)

ACTIONS = {
    # a second ~/init while configured boots the modules again: released and configured anew, so
    # a boot that fails ends unconfigured (never "inactive" with half-configured modules)
    "init": {UNCONFIGURED: Action(("configure",)), INACTIVE: Action(("cleanup", "configure")),
             ACTIVE: Action(reason="the modules are enabled (active): ~/disable first, then ~/init boots them again")},
    "enable": {UNCONFIGURED: Action(reason=f"the modules are not configured (unconfigured); {CONFIGURE_HINT}"),
               INACTIVE: Action(("activate",)), ACTIVE: CALL},
    "disable": {UNCONFIGURED: Action(reason="the modules are not configured (unconfigured): nothing to disable"),
                INACTIVE: CALL, ACTIVE: Action(("deactivate",))},
    "halt": {UNCONFIGURED: Action(reason="the buses are closed (unconfigured): nothing to halt"),
             INACTIVE: CALL, ACTIVE: CALL},
    "recover": {UNCONFIGURED: Action(reason=f"the modules are not configured (unconfigured); {CONFIGURE_HINT}"),
                INACTIVE: Action(reason="the modules are disabled (inactive): ~/enable (activate) enables them"),
                ACTIVE: CALL},
}


def action(service: str, state: str) -> Action:
    """What ``service`` (a key of ``ACTIONS``) does in lifecycle state ``state`` (a label; in a
    transition state or ``finalized`` it is refused: another transition is under way, or the node
    is done). KeyError for an unknown service."""
    per_state = ACTIONS[service]
    return per_state.get(state) or Action(reason=f"the node is {state}")


MEANING = {UNCONFIGURED: "buses closed", INACTIVE: "modules configured, torque off",
           ACTIVE: "modules enabled", FINALIZED: "shut down"}


def status(state: str, failure: str = "") -> tuple[int, str]:
    """(level, message) of the node's lifecycle status: OK when active, WARN otherwise (not enabled
    yet, exo_common.diagnostics' rule), ERROR while the last transition's ``failure`` stands (a
    configure that failed: no module is driven)."""
    text = f"{state}: {MEANING.get(state, 'in transition')}"
    if failure:
        return diagnostics.ERROR, f"{text}; {failure}"
    return (diagnostics.OK if state == ACTIVE else diagnostics.WARN), text
