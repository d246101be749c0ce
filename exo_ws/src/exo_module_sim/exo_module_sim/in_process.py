"""The simulated walk's emulated modules inside the control process (rclpy parameters, no vcan).

Where the kernel has no vcan the demo runs the driver on python-can's virtual bus with the emulated
modules in the same process. ``InProcessModules`` is the driver node's bus source
(exo_can_driver.can_driver_node.CanDriverNode ``bus_source``): it declares on the driver node (at
its construction; the modules are made at each configure, removed at each release)

- ``emulate_modules`` (bool, read at start): emulate every module of the parameter file on the
  virtual bus (needs ``interface:=virtual``); false = the driver opens its interface itself;
- ``emulator_seed`` (int, read at start): the plant's noise seed;
- ``inject`` (string, settable at run time): "module:kind" injects a fault now (emulator.FAULT_KINDS),

and makes one emulator per channel, attached inline (inline_bus.py): the modules see each frame
as it is sent, as on a wire.
"""
from __future__ import annotations

from exo_common.parameters import NodeParameters

from .emulator import ModuleEmulator
from .inline_bus import FastVirtualBus, attach_inline
from .node_parameters import IN_PROCESS, parse_inject


class InProcessModules:
    def __init__(self):
        self.emulators: list[tuple[FastVirtualBus, ModuleEmulator]] = []
        self._driver_buses: list[FastVirtualBus] = []

    def declare(self, node, cfg):
        """The parameters above, on the driver node (at its construction); a parameter mistake
        ends the process here."""
        self.parameters = NodeParameters(node, IN_PROCESS)   # node_parameters.IN_PROCESS has what each one is
        self.parameters.on_change(self._on_parameter)
        if self.parameters.values["emulate_modules"] and cfg.interface != "virtual":
            raise SystemExit(f"{node.get_name()}: emulate_modules needs interface:=virtual (on vcan run "
                             "module_emulator as its own process)")

    def open(self, node, cfg):
        """The driver's buses (one per ``cfg.channels`` entry), or None when not emulating: at each
        configure of the driver node, the modules power up (boot-up) on fresh virtual buses."""
        if not self.parameters.values["emulate_modules"]:
            return None
        seed = self.parameters.values["emulator_seed"]
        self._driver_buses = [FastVirtualBus(channel=ch) for ch in cfg.channels]
        for b, ch in enumerate(cfg.channels):
            ebus = FastVirtualBus(channel=ch)
            emu = ModuleEmulator(ebus, cfg, seed=seed, bus_index=b)
            attach_inline(ebus, emu.network)
            self.emulators.append((ebus, emu))
        return list(self._driver_buses)

    def _on_parameter(self, name, value):
        """``inject`` (validated already): the fault now; ValueError (the reason) refuses it."""
        if name == "inject" and value:
            if not self.emulators:
                raise ValueError("no emulated modules in this process")
            try:
                self.emulators[0][1].inject(*parse_inject(value))
            except KeyError as exc:
                raise ValueError(str(exc)) from None

    def close(self):
        """After the driver closed (its release: cleanup, error, destroy): the emulators (the
        modules power down), then every bus made here. Harmless when nothing is open."""
        for ebus, emu in self.emulators:
            emu.close()
            ebus.shutdown()
        for bus in self._driver_buses:
            bus.shutdown()
        self.emulators, self._driver_buses = [], []
