"""The simulated walk's emulated modules beside the CAN driver (rclpy parameters, no vcan).

Where the kernel has no vcan the demo runs the driver on python-can's virtual bus with the emulated
modules next to its cycle (emulated_buses.EmulatedModules). ``InProcessModules`` is the driver
node's bus source (exo_can_driver.can_driver_node.CanDriverNode ``bus_source``): it declares on
the driver node (at its construction)

- ``emulate_modules`` (bool, read at start): emulate every module of the parameter file on the
  virtual bus (needs ``interface:=virtual``); false = the driver opens its interface itself;
- ``emulator_seed`` (int, read at start): the plant's noise seed;
- ``inject`` (string, settable at run time): "module:kind" injects a fault now (emulator.FAULT_KINDS),

and ``source(host)`` makes the EmulatedModules where the driver's cycle runs: in this process, or
in the cycle process ``host`` (exo_common.object_host.Host).
"""
from __future__ import annotations

from exo_common.parameters import NodeParameters

from .emulated_buses import EmulatedModules
from .node_parameters import IN_PROCESS, parse_inject


class InProcessModules:
    def __init__(self):
        self.modules = None   # EmulatedModules (or its proxy) once ``source`` made them

    def declare(self, node, cfg):
        """The parameters above, on the driver node (at its construction); a parameter mistake
        ends the process here."""
        self.parameters = NodeParameters(node, IN_PROCESS)   # node_parameters.IN_PROCESS has what each one is
        self.parameters.on_change(self._on_parameter)
        if self.parameters.values["emulate_modules"] and cfg.interface != "virtual":
            raise SystemExit(f"{node.get_name()}: emulate_modules needs interface:=virtual (on vcan run "
                             "module_emulator as its own process)")

    def source(self, host=None):
        """The driver Cycle's bus source: EmulatedModules (in ``host`` if given), or None when not
        emulating (the driver opens its interface)."""
        if not self.parameters.values["emulate_modules"]:
            return None
        seed = self.parameters.values["emulator_seed"]
        self.modules = EmulatedModules(seed) if host is None else host.new(
            "exo_module_sim.emulated_buses:EmulatedModules", seed)
        return self.modules

    def _on_parameter(self, name, value):
        """``inject`` (validated already): the fault now; ValueError (the reason) refuses it."""
        if name == "inject" and value:
            if self.modules is None:
                raise ValueError("no emulated modules running (emulate_modules is false)")
            self.modules.inject(*parse_inject(value))
