"""Start the exo node graph as separate processes with the packages' parameter files.

    exo-bringup [--bus auto|vcan|virtual] [--profile realtime|simulation|guest] [--rate HZ] [--log-dir DIR]
                [--namespace NS]

Processes: model_node (exo_model), control_process (this package: the CAN driver node and the
controller node in one process, the controller's update in the driver's bus cycle) and, on vcan,
module_emulator (exo_module_sim). On vcan (where the kernel has it) the emulator is its own process
on vcan0; otherwise the driver uses python-can's virtual bus with the emulated modules in the
control process. ``buses=2`` puts each leg on its own bus (two channels, modules 0-1 on the first,
2-3 on the second), so that 1 kHz fits the bus budget. The emulated modules model the exo on a test stand, so the model node is told
model_node.load:=suspended. The graph profile (exo_common.profile; default simulation: this VM's stall-tolerant
timeouts and rate) sets the timeouts and the bus cycle's rate; realtime = the parameter files as
they are. Every process is started in the graph's namespace (``-r __ns:=/exo``, the contract's
NAMESPACE; ``--namespace`` another, for a second graph in the same ROS domain), so the nodes'
relative topic names resolve to /exo/reference etc. Ctrl-C (SIGINT/SIGTERM) stops every process
(SIGINT, then SIGKILL after 5 s).
The processes and their parameters are graph_description's, the same description the launch file
``ros2 launch exo_bringup exo.launch.py`` starts on a real Jazzy install (the exo computer).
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
from exo_common import contract, leave_realtime
from exo_common import profile as graph_profile

from .graph_description import describe

BIN = Path(sys.executable).parent


def have_vcan(channel: str = "vcan0") -> bool:
    return Path(f"/sys/class/net/{channel}").exists()


def ros_env(domain: int | None = None) -> dict:
    """Environment of the graph: ROS domain ``domain`` (None: this process's ROS_DOMAIN_ID, else a
    random one of 1-100, a graph of its own), localhost-only discovery."""
    env = dict(os.environ)
    if domain is not None:   # given: it wins (a test's own domain, not the one a test before it set)
        env["ROS_DOMAIN_ID"] = str(domain)
    env.setdefault("ROS_DOMAIN_ID", str(random.randint(1, 100)))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


def watch_hint(env: dict) -> str:
    """How another shell of this computer joins the graph of ``env`` (its domain, localhost only)."""
    return (f"ROS domain {env['ROS_DOMAIN_ID']}, this computer only; watch from another shell with "
            f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']} exo-monitor (or ros2 with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST too)")


def effective_rate_hz(rate_hz: float | None = None, profile: str = "simulation") -> float:
    """The bus cycle's rate (Hz) of node_commands' graph: ``rate_hz``, else the graph profile's
    (exo_common.profile: simulation = the machine's), else the driver's parameter file's SYNC
    period's."""
    rate = rate_hz or graph_profile.load(profile).rate_hz()
    if rate:
        return float(rate)
    return 1.0 / can_config.load().sync_period_s


def ros_args(namespace: str = contract.NAMESPACE) -> list[str]:
    """The start of a graph process's ROS arguments: its nodes in ``namespace``."""
    return ["--ros-args", *contract.namespace_remap(namespace)]


def node_commands(bus: str, speed: float | None = None, extra: dict | None = None,
                  profile: str = "simulation", rate_hz: float | None = None, buses: int = 1,
                  namespace: str = contract.NAMESPACE) -> dict[str, list[str]]:
    """name -> argv of each process of the graph graph_description.describe gives (the driver with
    autostart), every process's nodes in ``namespace`` (a process added to these, e.g. a recorder,
    starts with ``ros_args(namespace)``); ``extra``: name -> more arguments of that process."""
    ros = ros_args(namespace)
    cmds = {name: [str(BIN / p.executable), *ros, *graph_profile.ros_args(p.parameters)]
            for name, p in describe(bus, profile, rate_hz, buses, speed).items()}
    for name, args in (extra or {}).items():
        cmds[name] += list(args)
    return cmds


class Graph:
    """The processes of one graph; ``stop()`` ends them all and keeps each one's CPU time (``cpu``)."""

    def __init__(self, commands: dict[str, list[str]], env: dict, log_dir: Path):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = env
        self.procs: dict[str, tuple[subprocess.Popen, object]] = {}
        self.started: dict[str, float] = {}
        self.cpu: dict[str, dict] = {}   # name -> {'cpu_s': user + system, 'wall_s': lifetime}
        self.add(commands)

    def add(self, commands: dict[str, list[str]]) -> None:
        """Start more processes (name -> argv; a name once only), each logging to log_dir/<name>.log."""
        for name, argv in commands.items():
            if name in self.procs:
                raise ValueError(f"the graph has a process {name!r} already")
            log = open(self.log_dir / f"{name}.log", "w")
            self.started[name] = time.monotonic()
            self.procs[name] = (subprocess.Popen(argv, env=self.env, stdout=log, stderr=subprocess.STDOUT), log)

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
                if not self._reap(name, p, time.monotonic() + 5):
                    # SIGKILL did not end it: it spins in the kernel (a SCHED_FIFO reaper,
                    # exo_common.leave_realtime); at normal priority the kernel lets it finish
                    n = leave_realtime.demote_process(p.pid)
                    done = self._reap(name, p, time.monotonic() + 10)
                    how = "it ended" if done else f"still there (/proc/{p.pid}/task/*/stack shows where)"
                    print(f"exo-bringup: {name} (pid {p.pid}) did not end on SIGKILL; {n} real-time thread(s) "
                          f"of it set to normal priority: {how}", file=sys.stderr)
            log.close()

    def cpu_cores(self) -> float:
        """The graph's CPU: the sum over its processes of CPU time over wall time (cores)."""
        return sum(c["cpu_s"] / c["wall_s"] for c in self.cpu.values() if c["wall_s"] > 0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="exo-bringup", description="start the exo node graph")
    ap.add_argument("--bus", choices=("auto", "vcan", "virtual"), default="auto")
    ap.add_argument("--profile", choices=graph_profile.names(), default="simulation",
                    help="the graph's rate and timeouts (exo_common/config/graph.yaml; default: simulation)")
    ap.add_argument("--rate", type=float, default=None, help="bus cycle Hz (default: the profile's)")
    ap.add_argument("--log-dir", type=Path, default=Path("out/bringup"))
    ap.add_argument("--namespace", default=contract.NAMESPACE,
                    help=f"the graph's ROS namespace (default {contract.NAMESPACE}: topics /{contract.NAMESPACE}/...)")
    args = ap.parse_args(argv)
    bus = ("vcan" if have_vcan() else "virtual") if args.bus == "auto" else args.bus
    try:
        commands = node_commands(bus, profile=args.profile, rate_hz=args.rate, namespace=args.namespace)
    except ValueError as exc:
        ap.error(str(exc))
    # the shell's ROS domain (ROS's default 0 if none), so that exo-monitor and ros2 in another
    # shell of this computer see the graph
    env = ros_env(domain=int(os.environ.get("ROS_DOMAIN_ID") or 0))
    graph = Graph(commands, env, args.log_dir)
    print(f"exo-bringup: bus {bus}, profile {args.profile} at {effective_rate_hz(args.rate, args.profile):.0f} Hz, "
          f"namespace {contract.ros_namespace(args.namespace)}, logs in {args.log_dir}; Ctrl-C stops")
    print(f"exo-bringup: {watch_hint(env)}")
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
