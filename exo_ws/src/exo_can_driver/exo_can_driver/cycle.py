"""What the bus cycle's process holds for the CAN driver node (rclpy-free).

One ``Cycle`` per driver node, for the node's life: the process's real-time set-up (realtime.py),
the CAN log, the monitoring relay that publishes the per-cycle topics, the bus source (emulated
modules, or None: the driver opens its interface) and, composed, the controller whose update runs
in the cycle thread. At each configure ``open()`` makes the CanDriver on fresh buses; ``release()``
closes it again.

Alone (the HIL driver tests, a host-side controller of one's own) the node keeps its Cycle in its
own process. Composed (exo_bringup.control_process) the Cycle and everything in it lives in the
cycle process (exo_common.object_host), which imports no rclpy, and the node uses it through a
proxy: the same calls, so the node's code is one.

``controller``: ``update(feedback) -> (positions, torques)`` (driver.CanDriver.update),
``monitor_fill(*blocks)`` (the record's blocks after the driver's own, in ``monitor.blocks``
order), e.g. exo_control.cycle_update.CycleUpdate. ``bus_source``: ``open(cfg)`` -> one python-can
bus per channel, or None for the driver's own; ``close()``.
"""
from __future__ import annotations

from dataclasses import dataclass

from exo_common import object_host
from exo_common.monitor_relay import MonitorRelay

from . import realtime
from .can_log import CanLog
from .config import BusConfig
from .driver import CanDriver, DriverStatus


@dataclass(frozen=True)
class CycleStatus:
    """One look at the Cycle for the driver node's /diagnostics (``Cycle.status``): ``driver`` the
    driver's (None while released); the monitoring relay's ``monitor_up`` (its DDS side publishes),
    ``monitor_alive`` (its process runs), ``monitor_dropped`` / ``monitor_behind`` (records); the CAN
    log's ``log_frames`` written and ``log_dropped``; ``realtime`` what each real-time measure did."""
    driver: DriverStatus | None
    monitor_up: bool
    monitor_alive: bool
    monitor_dropped: int
    monitor_behind: int
    log_frames: int
    log_dropped: int
    realtime: dict


class Cycle:
    def __init__(self, cfg: BusConfig, settings: realtime.Settings, can_log: str, monitor: dict,
                 bus_source=None, controller=None):
        """``cfg``, ``settings``: the node's, as its parameters gave them (validated there);
        ``can_log``: path ("" none; one log for the Cycle's life, appended to by each driver);
        ``monitor``: MonitorRelay's arguments."""
        self.cfg = cfg
        self.realtime = settings
        # what each real-time measure did (the node's /diagnostics): the process's now, the cycle
        # thread's when it starts
        self.realtime_report = realtime.apply_to_process(self.realtime)
        self.can_log = CanLog(can_log) if can_log else None
        self.monitor = MonitorRelay(**monitor).start()
        self.bus_source, self.controller = bus_source, controller
        self.driver: CanDriver | None = None

    def open(self) -> CanDriver:
        """A driver on fresh buses (not initialised: its ``init()`` boots the modules)."""
        self.release()
        buses = self.bus_source.open(self.cfg) if self.bus_source is not None else None
        try:
            drv = CanDriver(self.cfg, buses=buses, can_log=self.can_log)
        except BaseException:
            if self.bus_source is not None:
                self.bus_source.close()
            raise
        drv.on_cycle = self._on_cycle
        drv.on_thread_start = lambda: self.realtime_report.update(realtime.apply_to_thread(self.realtime))
        drv.gil_hold_s = self.realtime.gil_hold * self.cfg.sync_period_s
        drv.idle = object_host.serving()   # in the cycle process: its requests between cycles
        if self.controller is not None:
            drv.update = self.controller.update
        self.driver = drv
        return drv

    def _on_cycle(self, fb, commanded: bool):
        """In the cycle thread: the cycle's states (and the controller's outputs) to the relay."""
        blocks = self.monitor.blocks_views
        blocks[0].fill(fb.t_sync, fb.position, fb.velocity, fb.torque)
        if self.controller is not None:
            self.controller.monitor_fill(*blocks[1:])
        self.monitor.publish()

    def release(self) -> None:
        """The driver's orderly stop (disable, shutdown, NMT pre-operational), then stop the cycle,
        close the buses, then the bus source's. Harmless when nothing is open."""
        drv, self.driver = self.driver, None
        if drv is not None:
            drv.close(stop_log=False)
            if self.bus_source is not None:
                self.bus_source.close()

    def status(self) -> CycleStatus:
        """All of it in one call (composed: one request to the cycle process per /diagnostics)."""
        drv, m = self.driver, self.monitor
        relay = (m.up, m.alive, m.dropped, m.behind) if m is not None else (False, False, 0, 0)   # None: closed
        return CycleStatus(drv.status() if drv is not None else None, *relay, self.log_frames(), self.log_dropped(),
                           dict(self.realtime_report))

    def log_frames(self) -> int:
        return self.can_log.frames if self.can_log is not None else 0

    def log_dropped(self) -> int:
        """Frames the CAN log's writer lost (it was more than its ring behind)."""
        return self.can_log.dropped if self.can_log is not None else 0

    def close(self) -> None:
        """Release, the relay (after it published what the ring holds), the log; once."""
        if self.monitor is None:
            return
        self.release()
        self.monitor.close()
        self.monitor = None
        if self.can_log is not None:
            self.can_log.stop()
