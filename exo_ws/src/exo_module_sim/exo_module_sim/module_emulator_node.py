"""ROS 2 shell of the module emulator: emulated hip/knee modules on a SocketCAN (vcan) or virtual bus.

Parameters: the package's can_driver.yaml (bus, node ids, scaling), plus ``seed`` (plant noise),
``emulate`` (module names; empty = all of the parameter file), ``faults`` (list of
"module:kind:at_s", at_s seconds after the module went OPERATIONAL; kinds: see emulator.FAULT_KINDS),
``drive_options`` ("module:option": the variations of real drives, emulator.OPTIONS), ``bus_index``
and ``inject`` (set at run time to "module:kind" to inject a fault now, e.g.
``ros2 param set /exo/module_emulator inject right_knee_motor:overcurrent``); node_parameters.EMULATOR
describes them. Every one but ``inject`` is read at start (read-only).
Publishes /diagnostics (the emulated modules' own view: state, output torque, angle, temperature).
"""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from exo_common import contract, diagnostics
from exo_common.ros_io import diagnostic_status, run

from exo_can_driver import cia402
from exo_can_driver.bus_open import BusOpenError, open_bus
from exo_can_driver.ros_shell import bus_config, declare_bus_parameters

from .emulator import ModuleEmulator
from .node_parameters import EMULATOR, parse_fault, parse_inject, parse_options


class ModuleEmulatorNode(Node):
    def __init__(self):
        super().__init__(contract.MODULE_EMULATOR)
        prm = declare_bus_parameters(self, EMULATOR)
        self.cfg = bus_config(self)   # SystemExit (one line) where the parameters do not fit together
        faults = [parse_fault(f) for f in prm.values["faults"] if f]
        names = [n for n in prm.values["emulate"] if n] or None
        b = prm.values["bus_index"]
        if b >= len(self.cfg.channels):
            raise SystemExit(f"module_emulator: parameter bus_index:={b} refused: must index channels "
                             f"(0..{len(self.cfg.channels) - 1} for {list(self.cfg.channels)})")
        known = [m.name for m in self.cfg.modules]
        unknown = [n for n in names or () if n not in known]
        if unknown:
            raise SystemExit(f"module_emulator: parameter emulate:={names} refused: {unknown} are not modules "
                             f"of the parameter file ({', '.join(known)})")
        try:
            self.bus = open_bus(self.cfg.interface, self.cfg.channels[b], self.cfg.bitrate)
        except BusOpenError as exc:
            raise SystemExit(f"module_emulator: {exc}") from None
        self.emu = ModuleEmulator(self.bus, self.cfg, names, faults, seed=self.get_parameter("seed").value,
                                  bus_index=b, options=parse_options(prm.values["drive_options"]))
        self.diag_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, 10)
        self.create_timer(0.2, self.publish_diagnostics)
        prm.on_change(self.on_parameter)
        self.get_logger().info(f"emulating {sorted(self.emu.snapshot())} on {self.cfg.interface}:"
                               f"{self.cfg.channels[b]}" + (f", faults {faults}" if faults else ""))

    def on_parameter(self, name, value):
        """``inject`` (validated already): the fault now; KeyError (a module not emulated here) refuses it."""
        if name == "inject" and value:
            try:
                self.emu.inject(*parse_inject(value))
            except KeyError as exc:
                raise ValueError(str(exc)) from None

    def publish_diagnostics(self):
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        for name, s in self.emu.snapshot().items():
            level = (diagnostics.ERROR if s["state"] == cia402.FAULT else
                     diagnostics.OK if s["state"] == cia402.ENABLED else diagnostics.WARN)
            arr.status.append(diagnostic_status(contract.emulator_status(name), "emulated", level, s["state"], s.items()))
        net = self.emu.network   # what reached the modules' receive path and went no further
        counts = {k: getattr(net, k) for k in ("foreign_frames", "malformed_frames", "callback_errors")}
        level = diagnostics.ERROR if counts["callback_errors"] else diagnostics.OK
        arr.status.append(diagnostic_status(contract.EMULATOR_BUS_STATUS, "emulated", level,
                                            ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in counts.items()),
                                            counts.items()))
        self.diag_pub.publish(arr)

    def destroy_node(self):
        self.emu.close()
        self.bus.shutdown()
        super().destroy_node()


def main(args=None):
    run(ModuleEmulatorNode, args)


if __name__ == "__main__":
    main()
