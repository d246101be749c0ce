"""Start the exo node graph as separate processes with the packages' parameter files.

    exo-bringup [--bus auto|vcan|virtual] [--log-dir DIR]

Processes: model_node (exo_model), control_process (this package: the CAN driver node and the
controller node in one process, the controller's update in the driver's bus cycle) and, on vcan,
module_emulator (exo_module_sim). On vcan (where the kernel has it) the emulator is its own process
on vcan0; otherwise the driver uses python-can's virtual bus with the emulated modules in the
control process. ``buses=2`` puts each leg on its own bus (two channels, modules 0-1 on the first,
2-3 on the second), so that 1 kHz fits the bus budget. The emulated modules model the exo on a test stand, so the model node is told
model_node.load:=suspended. Ctrl-C (SIGINT/SIGTERM) stops every process (SIGINT, then SIGKILL after 5 s).
On a real exo computer: ``ros2 run`` each node with the same parameters, or the launch file
``ros2 launch exo_bringup exo.launch.py`` (real Jazzy installs).
"""
from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

from exo_can_driver import config as can_config

BIN = Path(sys.executable).parent


def have_vcan(channel: str = "vcan0") -> bool:
    return Path(f"/sys/class/net/{channel}").exists()


def ros_env(domain: int | None = None) -> dict:
    """Environment of the graph: its own ROS domain, localhost-only discovery."""
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(domain if domain is not None else random.randint(1, 100)))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


# This development VM (2 cores, four Python processes at 500 Hz) stalls processes for 100-270 ms now
# and then (measured); a simulated walk here gets watchdog timeouts with that margin. The parameter
# files keep the real-time values for the exo computer; --realtime-timeouts uses them.
SIM_TIMEOUTS = {
    "control": ["-p", "feedback_timeout_s:=0.5", "-p", "module_timeout_s:=0.6", "-p", "heartbeat_timeout_s:=0.4",
                "-p", "command_timeout_s:=0.4", "-p", "stale_command_s:=0.03",
                "-p", "reference_timeout_s:=0.4", "-p", "state_timeout_s:=0.4"],
    "emulator": ["-p", "heartbeat_timeout_s:=0.4", "-p", "command_timeout_s:=0.4"],
    "model": ["-p", "model_node.horizon_s:=0.4"],   # the reference chunk's horizon: a gap longer than it is a FAULT
}


# Four Python processes at 500 Hz plus a probe need ~2.3 CPUs (measured: driver with in-process
# emulator 0.7, controller 0.45, model 0.2, probe 0.15, plus the virtual bus's copies). Measured on
# this 2-core VM, demo of 4 strides: at 500 Hz 161-652 control cycles missed and 3 of 4 runs faulted
# (knee overspeed, hip out of range); at 250 Hz none missed, 1.0-2.9 deg RMS.
FULL_RATE_MIN_CPUS = 4
REDUCED_RATE_HZ = 250.0


def machine_rate_hz() -> float | None:
    """The graph's rate on this machine: None (the parameter files' 500 Hz) with at least
    FULL_RATE_MIN_CPUS cores, else REDUCED_RATE_HZ."""
    return None if (os.cpu_count() or 1) >= FULL_RATE_MIN_CPUS else REDUCED_RATE_HZ


def effective_rate_hz(rate_hz: float | None) -> float:
    """The bus cycle's rate (Hz) for node_commands' ``rate_hz``: that, or for None the driver's
    parameter file's SYNC period."""
    if rate_hz:
        return float(rate_hz)
    return 1.0 / can_config.load().sync_period_s


def bus_layout(bus: str, buses: int) -> list[str]:
    """ROS arguments of the bus layout: the channels and, for two buses, one leg on each."""
    if buses not in (1, 2):
        raise ValueError(f"buses must be 1 or 2, got {buses}")
    names = {"vcan": ["vcan0", "vcan1"], "virtual": ["exo"] if buses == 1 else ["exo0", "exo1"]}[bus][:buses]
    args = ["-p", f"channels:=[{', '.join(names)}]"]
    if buses == 2:
        args += ["-p", "modules.bus:=[0, 0, 1, 1]"]
    return args


def node_commands(bus: str, speed: float | None = None, extra: dict | None = None,
                  sim_timeouts: bool = True, rate_hz: float | None = None, buses: int = 1) -> dict[str, list[str]]:
    """name -> argv of each process of the graph; ``rate_hz`` overrides the parameter file's bus
    cycle (SYNC) rate, 500 Hz; ``buses`` 1 or 2 (one per leg)."""
    extra = extra or {}
    to = SIM_TIMEOUTS if sim_timeouts else {"control": [], "emulator": [], "model": []}
    speed_args = ["-p", f"gait.speed_m_s:={float(speed)}"] if speed is not None else []
    sync = ["-p", f"sync_period_s:={1.0 / rate_hz}"] if rate_hz else []
    layout = bus_layout(bus, buses)
    cmds = {"model_node": [str(BIN / "model_node"), "--ros-args", "-p", "model_node.load:=suspended", *speed_args, *to["model"]]}
    if bus == "vcan":
        cmds["module_emulator"] = [str(BIN / "module_emulator"), "--ros-args", "-p", "interface:=socketcan",
                                   *layout, *to["emulator"], *sync]
        cmds["control_process"] = [str(BIN / "control_process"), "--ros-args", "-p", "interface:=socketcan",
                                   *layout, "-p", "autostart:=true", *to["control"], *sync]
    else:
        cmds["control_process"] = [str(BIN / "control_process"), "--ros-args", "-p", "interface:=virtual",
                                   *layout, "-p", "emulate_modules:=true", "-p", "autostart:=true",
                                   *to["control"], *sync]
    for name, args in extra.items():
        cmds[name] += list(args)
    return cmds


class Graph:
    """The processes of one graph; ``stop()`` ends them all and keeps each one's CPU time (``cpu``)."""

    def __init__(self, commands: dict[str, list[str]], env: dict, log_dir: Path):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.procs: dict[str, tuple[subprocess.Popen, object]] = {}
        self.started: dict[str, float] = {}
        self.cpu: dict[str, dict] = {}   # name -> {'cpu_s': user + system, 'wall_s': lifetime}
        for name, argv in commands.items():
            log = open(self.log_dir / f"{name}.log", "w")
            self.started[name] = time.monotonic()
            self.procs[name] = (subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT), log)

    def dead(self) -> list[str]:
        return [f"{n} (exit {p.returncode}; see {self.log_dir / (n + '.log')})"
                for n, (p, _) in self.procs.items() if p.poll() is not None]

    def _reap(self, name: str, p: subprocess.Popen, until: float) -> bool:
        """Wait for ``p`` until ``until`` (monotonic s), keeping its resource usage; False if still running."""
        while True:
            try:
                pid, status, usage = os.wait4(p.pid, os.WNOHANG)
            except ChildProcessError:   # reaped already (poll() in dead())
                return True
            if pid:
                p.returncode = os.waitstatus_to_exitcode(status)
                self.cpu[name] = {"cpu_s": usage.ru_utime + usage.ru_stime,
                                  "wall_s": time.monotonic() - self.started[name]}
                return True
            if time.monotonic() >= until:
                return False
            time.sleep(0.02)

    def stop(self, grace: float = 5.0):
        for p, _ in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        end = time.monotonic() + grace
        for name, (p, log) in self.procs.items():
            if not self._reap(name, p, end):
                p.kill()
                self._reap(name, p, time.monotonic() + 5)
            log.close()

    def cpu_cores(self) -> float:
        """The graph's CPU: the sum over its processes of CPU time over wall time (cores)."""
        return sum(c["cpu_s"] / c["wall_s"] for c in self.cpu.values() if c["wall_s"] > 0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="exo-bringup", description="start the exo node graph")
    ap.add_argument("--bus", choices=("auto", "vcan", "virtual"), default="auto")
    ap.add_argument("--log-dir", type=Path, default=Path("out/bringup"))
    args = ap.parse_args(argv)
    bus = ("vcan" if have_vcan() else "virtual") if args.bus == "auto" else args.bus
    env = ros_env()
    graph = Graph(node_commands(bus), env, args.log_dir)
    print(f"exo-bringup: bus {bus}, ROS_DOMAIN_ID {env['ROS_DOMAIN_ID']}, logs in {args.log_dir}; Ctrl-C stops")
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    try:
        while not stop and not graph.dead():
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    dead = graph.dead()
    graph.stop()
    if dead:
        print("exo-bringup: stopped because " + ", ".join(dead), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
