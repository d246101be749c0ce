"""The emulated modules on python-can's virtual bus, as the CAN driver's bus source (rclpy-free).

``EmulatedModules(seed)`` is exo_can_driver.cycle.Cycle's ``bus_source``: at each ``open(cfg)``
(each configure of the driver) every module of ``cfg`` powers up (boot-up) on fresh virtual
buses, one emulator per channel, attached inline (inline_bus.py: the modules see each frame as it
is sent, as on a wire); the driver gets its own end of each bus. ``close()`` (the driver's release)
powers them down. ``inject(module, kind)``: a fault now (emulator.FAULT_KINDS). It lives wherever
the driver's cycle does (composed: the cycle process).
"""
from __future__ import annotations

from .emulator import ModuleEmulator
from .inline_bus import DriverVirtualBus, FastVirtualBus, attach_inline


class EmulatedModules:
    def __init__(self, seed: int = 0):
        self.seed = int(seed)   # the plant's noise seed
        self.emulators: list[tuple[FastVirtualBus, ModuleEmulator]] = []
        self._driver_buses: list[DriverVirtualBus] = []

    def open(self, cfg) -> list[DriverVirtualBus]:
        """The driver's buses, one per ``cfg.channels`` entry, with the modules powered up on them."""
        self.close()
        self._driver_buses = [DriverVirtualBus(channel=ch) for ch in cfg.channels]
        for b, ch in enumerate(cfg.channels):
            ebus = FastVirtualBus(channel=ch)
            emu = ModuleEmulator(ebus, cfg, seed=self.seed, bus_index=b)
            attach_inline(ebus, emu.network)
            self.emulators.append((ebus, emu))
        return list(self._driver_buses)

    def inject(self, module: str, kind: str) -> None:
        """The fault now; ValueError (the reason) when there is no such module or nothing is emulated."""
        if not self.emulators:
            raise ValueError("no emulated modules running (the driver is not configured)")
        for _, emu in self.emulators:   # one emulator per bus: the one that has the module
            try:
                emu.inject(module, kind)   # an unknown kind: its ValueError, from the first
                return
            except KeyError:   # not on this bus
                continue
        raise ValueError(f"module {module!r} is not emulated here")

    def close(self) -> None:
        """The emulators (the modules power down), then every bus made here; harmless when closed."""
        for ebus, emu in self.emulators:
            emu.close()
            ebus.shutdown()
        for bus in self._driver_buses:
            bus.shutdown()
        self.emulators, self._driver_buses = [], []
