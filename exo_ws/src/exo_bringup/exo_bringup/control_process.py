"""The control process: the CAN driver node and the controller node composed in one process.

    ros2 run exo_bringup control_process --ros-args [-p name:=value ...]

As ros2_control's controller_manager: one real-time thread (the driver's bus cycle) reads the
modules' TPDO1s, calls the controller's update and writes the RPDO1s, with no DDS hop between
measurement and command. ROS stays off that path, out of its interpreter: the cycle thread, the
driver, the controller's core and (emulated) the modules live in the cycle process, a child of
this one that imports no rclpy (exo_common.object_host); the nodes' subscriptions, services,
parameters and /diagnostics run here and reach the cycle through proxies; the per-cycle topics
are published by the driver's monitoring relay, a process of its own fed through shared memory
(exo_common.monitor_relay). So not even the GIL is shared between the cycle and ROS::

    control_process (rclpy)            cycle process (no rclpy)            relay (rclpy)
    driver node, controller node  -->  SYNC k | TPDO1 x N -> update ->  --> /exo/motor_states,
    (references, services, params,     RPDO1 x N | SYNC k+1 ...             /exo/motor_commands,
     /diagnostics: object_host)        records into the shared ring         /exo/joint_states

The driver node is a managed (lifecycle) node: ``autostart:=true`` (exo-bringup, the demo, the
launch file) configures and activates it at start, else ``ros2 lifecycle set /can_driver
configure`` then ``activate`` (or /can_driver/init, /can_driver/enable). The controller is built
from the driver's module names (its parameters) before any of that; with ``emulate_modules`` the
emulated modules power up at each configure and go at each cleanup.

Parameters: the driver node's (exo_can_driver/config/can_driver.yaml, node name can_driver, its
``realtime.*`` set-up of the cycle thread) and the controller's (exo_control/config/
exo_control.yaml, node name controller). Publication is asynchronous (Fast DDS's publisher thread
writes; RMW_FASTRTPS_PUBLICATION_MODE in the environment overrides it), and the per-cycle topics
leave from the relay process, so a stopped subscriber cannot hold up the cycle.
"""
from __future__ import annotations

import os

from exo_can_driver.can_driver_node import CanDriverNode
from exo_control.controller_node import ControllerNode
from exo_module_sim.in_process import InProcessModules
from exo_common.object_host import Host, HostGone
from exo_common.ros_io import run_nodes


def build(host: Host):
    # emulate_modules:=true (the simulated walk without vcan): the emulated modules in the cycle process
    driver = CanDriverNode(composed=True, bus_source=InProcessModules())
    # the driver node starts unconfigured (lifecycle): its module names come from its parameters;
    # halt and recover act on the modules of whatever driver the node holds when called
    controller = ControllerNode(driver.names, driver.halt, driver.recover, host=host)
    driver.attach(host, controller.cycle_update, controller.monitor_topics)
    # in this order: the driver's cycle (and with it the controller's update) stops first
    return [driver, controller]


def main(args=None):
    os.environ.setdefault("RMW_FASTRTPS_PUBLICATION_MODE", "ASYNCHRONOUS")
    host = Host("cycle")   # started first: it imports its modules while this process starts rclpy
    try:
        run_nodes(lambda: build(host), args)
    except HostGone as exc:   # the cycle gone: found by a call to it, or by the driver node's check
        raise SystemExit(f"control_process: {exc}; the modules' watchdogs have taken the torque off. "
                         "Start the control process again") from None
    finally:
        host.close()


if __name__ == "__main__":
    main()
