"""CPU time of one bus cycle in the simulated walk's cycle process (a benchmark, not a test).

What one SYNC period costs the cycle process when the emulated modules answer inline (as in the
demo: exo_module_sim.emulated_buses): SYNC, the modules' SYNC handling and TPDO1s, the driver's
read, the controller's update (exo_control.controller.Controller on a reference chunk, through
exo_control.cycle_update.CycleUpdate), the RPDO1s and the modules' RPDO handling with the plant's
step, and the CAN log's hand-over of every frame, as in the demo (the file in a temporary
directory; its writer is a process of its own and not in the figure, as the monitoring relay is
not). The cycles run back to back in this thread (``CanDriver._cycle``, the cycle thread's body,
with the periodic thread stopped), so the figure is CPU, not waiting: process CPU time (every thread: the Notifiers, the emulator's
watchdog) over the cycles, per cycle, and wall time per cycle.

The baseline is the same cycle of another revision (default ``HEAD``: the committed code against
the working tree), its packages extracted with ``git archive`` and run in a subprocess of their
own; the revisions take turns of ``--turn`` cycles so that the changing load of this shared
machine falls on both alike. Printed: per revision the median over turns of CPU us per cycle and
wall us per cycle, and the ratio base / this.

    .venv/bin/python benchmarks/cycle_cost.py [--cycles 20000] [--turn 2000] [--buses 1|2] [--base HEAD]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SRC = "exo_ws/src"


def worker(buses: int) -> None:
    """Reads a number of cycles per line on stdin, runs them, answers one JSON line."""
    import logging

    import numpy as np
    from exo_can_driver import config, driver
    from exo_can_driver.can_log import CanLog
    from exo_common import contract, profile
    from exo_control import params as control_params
    from exo_control.controller import Controller
    from exo_control.cycle_update import CycleUpdate
    from exo_control.trajectory import Chunk
    from exo_model import params as model_params
    from exo_module_sim.emulated_buses import EmulatedModules

    logging.disable(logging.WARNING)
    tag = os.getpid()
    channels = [f"cost-{tag}-{b}" for b in range(buses)]
    over = dict(profile.load("simulation").overrides["can_driver"])
    # the modules' command and host-heartbeat watchdogs and the driver's stale-feedback timeout at
    # a minute (0 = off is refused by the file's rules): between its turns a rig is silent while
    # the other one runs (a turn of ~1 s left the driver's 1 s feedback timeout tripped at the
    # next turn's first cycle, whose SYNC brings the plant up to time first)
    over.update(command_timeout_s=60.0, heartbeat_timeout_s=60.0, feedback_timeout_s=60.0)
    p = {**config.raw(), **over, "interface": "virtual", "channels": channels}
    if buses == 2:   # one leg per bus
        p["modules"] = {**p["modules"], "bus": [0 if n.startswith("left") else 1 for n in p["modules"]["names"]]}
    cfg = config.from_dict(p)
    source = EmulatedModules()
    log_dir = tempfile.TemporaryDirectory()
    can_log = CanLog(Path(log_dir.name) / "can.log")
    drv = driver.CanDriver(cfg, buses=source.open(cfg), can_log=can_log)
    joints = list(contract.JOINTS)
    core = Controller(joints, model_params.load(), control_params.load())
    upd = CycleUpdate(core, [m.name for m in cfg.modules])
    drv.update = upd.update
    drv.init()
    drv.enable()
    drv.stop_cycle()   # from here the cycles run in this thread, back to back
    for entry in drv.buses:   # what start_cycle tells its buses while the cycle runs
        entry.network.bus.cycle_reads = True
    n = 41

    def reference(t0):
        t = np.linspace(0.0, 20.0, n)   # longer than a turn
        pos = np.column_stack([0.05 * np.sin(t), -0.3 + 0.0 * t, 0.05 * np.cos(t), -0.3 + 0.0 * t])
        core.reference = Chunk(tuple(joints), t0, t, pos, np.zeros_like(pos), np.zeros_like(pos),
                               np.zeros_like(pos))

    reference(time.time())
    drv._cycle(time.monotonic())
    ok, msg = core.enable(True)
    if not ok:
        raise SystemExit(f"cycle_cost: the controller did not enable: {msg}")
    for line in sys.stdin:
        k = int(line)
        reference(time.time())
        c0, w0 = time.process_time(), time.perf_counter()
        for _ in range(k):
            drv._cycle(time.monotonic())
            # the GIL to the other threads once a cycle, as the cycle thread's sleep until its next
            # deadline gives it: back to back without it, the modules' heartbeat threads got it so
            # seldom (CPython's 5 ms switch interval, a dozen threads) that their heartbeats timed out
            time.sleep(0)
            if core.state not in ("STANDING", "WALKING"):
                raise SystemExit(f"cycle_cost: controller {core.state}: {core.sm.reason}")
        c1, w1 = time.process_time(), time.perf_counter()
        print(json.dumps({"cpu_us": (c1 - c0) / k * 1e6, "wall_us": (w1 - w0) / k * 1e6}), flush=True)
    drv.close()
    source.close()
    log_dir.cleanup()


def tree(rev: str, into: Path) -> Path:
    """exo_ws/src of revision ``rev`` extracted into ``into``."""
    tar = subprocess.run(["git", "-C", str(REPO), "archive", rev, SRC], check=True, capture_output=True).stdout
    with tarfile.open(fileobj=BytesIO(tar)) as t:
        t.extractall(into, filter="data")
    return into / SRC


def start(src: Path, buses: int) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(str(p) for p in sorted(src.iterdir()) if p.is_dir())}
    return subprocess.Popen([sys.executable, __file__, "--worker", str(buses)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=env)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cycles", type=int, default=20000)
    ap.add_argument("--turn", type=int, default=2000)
    ap.add_argument("--buses", type=int, choices=(1, 2), default=1)
    ap.add_argument("--base", default="HEAD")
    ap.add_argument("--worker", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        worker(a.worker)
        return
    with tempfile.TemporaryDirectory() as tmp:
        rigs = {f"base ({a.base})": start(tree(a.base, Path(tmp)), a.buses), "this tree": start(REPO / SRC, a.buses)}
        figures = {name: [] for name in rigs}
        for _ in range(max(1, a.cycles // a.turn)):
            for name, p in rigs.items():
                p.stdin.write(f"{a.turn}\n")
                p.stdin.flush()
                line = p.stdout.readline()
                if not line:
                    raise SystemExit(f"cycle_cost: the {name} worker ended (see its error above)")
                figures[name].append(json.loads(line))
        for p in rigs.values():
            p.stdin.close()
            p.wait(10)
    print(f"one bus cycle, {a.buses} bus(es), 4 modules inline, {a.cycles} cycles in turns of {a.turn}:")
    med = {}
    for name, f in figures.items():
        med[name] = {k: statistics.median(x[k] for x in f) for k in ("cpu_us", "wall_us")}
        print(f"  {name:<16} CPU {med[name]['cpu_us']:7.1f} us/cycle   wall {med[name]['wall_us']:7.1f} us/cycle")
    (b, bm), (_, tm) = list(med.items())
    print(f"  ratio {b} / this tree: CPU {bm['cpu_us'] / tm['cpu_us']:.2f}, wall {bm['wall_us'] / tm['wall_us']:.2f}")


if __name__ == "__main__":
    main()
