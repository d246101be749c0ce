"""ROS 2 shell of the module emulator: emulated hip/knee modules on a SocketCAN (vcan) or virtual bus.

Parameters: the package's can_driver.yaml (bus, node ids, scaling), plus ``seed`` (plant noise),
``emulate`` (module names; empty = all of the parameter file), ``faults`` (list of
"module:kind:at_s", at_s seconds after the module went OPERATIONAL; kinds: see emulator.FAULT_KINDS)
and ``inject`` (set at run time to "module:kind" to inject a fault now, e.g.
``ros2 param set /exo/module_emulator inject right_knee_motor:overcurrent``).
Publishes /diagnostics (the emulated modules' own view: state, output torque, angle, temperature).
"""
from __future__ import annotations

import can
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node

from exo_common import contract, diagnostics
from exo_common.ros_io import diagnostic_status, run

from exo_can_driver import cia402
from exo_can_driver.ros_shell import bus_config, declare_bus_parameters

from .emulator import Fault, ModuleEmulator


def parse_fault(text: str) -> Fault:
    try:
        module, kind, at = text.split(":")
        return Fault(module, kind, float(at))
    except ValueError as exc:
        raise ValueError(f"fault {text!r}: expected 'module:kind:at_s' ({exc})") from None


class ModuleEmulatorNode(Node):
    def __init__(self):
        super().__init__(contract.MODULE_EMULATOR)
        declare_bus_parameters(self, {"seed": 0, "emulate": [""], "faults": [""], "inject": "",
                                      "bus_index": 0})
        try:
            self.cfg = bus_config(self)
        except ValueError as exc:
            raise SystemExit(f"module_emulator: {exc}") from None
        faults = [parse_fault(f) for f in self.get_parameter("faults").value if f]
        names = [n for n in self.get_parameter("emulate").value if n] or None
        b = self.get_parameter("bus_index").value
        self.bus = can.Bus(interface=self.cfg.interface, channel=self.cfg.channels[b], bitrate=self.cfg.bitrate)
        self.emu = ModuleEmulator(self.bus, self.cfg, names, faults, seed=self.get_parameter("seed").value,
                                  bus_index=b)
        self.diag_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, 10)
        self.create_timer(0.2, self.publish_diagnostics)
        self.add_on_set_parameters_callback(self.on_parameters)
        self.get_logger().info(f"emulating {sorted(self.emu.snapshot())} on {self.cfg.interface}:"
                               f"{self.cfg.channels[b]}" + (f", faults {faults}" if faults else ""))

    def on_parameters(self, params):
        for p in params:
            if p.name == "inject" and p.value:
                try:
                    module, kind = p.value.split(":")
                    self.emu.inject(module, kind)
                except (ValueError, KeyError) as exc:
                    return SetParametersResult(successful=False, reason=f"inject {p.value!r}: {exc}")
        return SetParametersResult(successful=True)

    def publish_diagnostics(self):
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        for name, s in self.emu.snapshot().items():
            level = (diagnostics.ERROR if s["state"] == cia402.FAULT else
                     diagnostics.OK if s["state"] == cia402.ENABLED else diagnostics.WARN)
            arr.status.append(diagnostic_status(contract.emulator_status(name), "emulated", level, s["state"], s.items()))
        self.diag_pub.publish(arr)

    def destroy_node(self):
        self.emu.close()
        self.bus.shutdown()
        super().destroy_node()


def main(args=None):
    run(ModuleEmulatorNode, args)


if __name__ == "__main__":
    main()
