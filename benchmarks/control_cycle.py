"""The real-time control cycle judged from the wire (issue 12): runs the demo per scenario, reads
its CAN log with tests/can_wire.py (not with the driver's code), runs the empty-loop baseline
(benchmarks/empty_loop.py) at the same rate, SCHED_FIFO priority and CPU latency request (the
demo's realtime.cpu_latency_us) for the same duration right after each demo under the same load,
and prints one table of figures, ratios and PASS/FAIL.

Scenarios (``--scenarios``, comma-separated):
  500      ``demo --rate 500``
  1000x2   ``demo --rate 1000 --buses 2`` (skipped, said so, when the demo has no --buses)
  load     500 Hz with two busy-loop processes at the demo's own (normal) priority, one per core
           (the baseline runs under the same load)
  freeze   500 Hz; the recorder, the model node and an exo-monitor started against the demo's ROS
           domain are each stopped (SIGSTOP) for ``--freeze-s`` (0.3 s) ``--freezes`` (50) times,
           one at a time in turn every ``--freeze-every`` s (1.0) from the start of the walk

Targets (from the wire over the span in which every module answered SYNC): no SYNC period under
80 % of nominal; the fractions of periods over 150 % and over 300 % at most twice the baseline's;
>= 99.9 % of cycles SYNC, every TPDO1, every RPDO1, next SYNC; last TPDO1 -> first RPDO1 p99
< 1 ms; from the demo's summary.json: expired_command_cycles 0, tracking RMS < 2 deg on every
joint. Printed only: the graph's CPU (summary.json ``cpu`` when the demo writes it, and measured
here from /proc over the walk: the demo's descendants' CPU time / wall time), bus load, TPDO1 lag,
timestamp order. For ``freeze`` only the SYNC periodicity is judged, and the table says where
its SYNC periods over 150 % fall against the freezes: during a target's stop, within 50 ms after
its resume, or at neither (the stops take 0.3 of each 1/3 s: nine tenths of the walk).
With each ratio the table prints what the counts weigh (``excess_p``): how likely as many long
periods as the wire's are if its true rate were just twice the baseline's. A walk has a handful of
them, and against a baseline with none a single one fails the ratio; p near 1 says such a FAIL (or
PASS) is chance, p < 0.05 that the excess is real (``--strides`` longer gives the counts weight).
``--repeat N`` runs the scenarios N times in turn (each with its own baseline, so that the hour's
changes fall on every scenario alike) and pools each scenario's long periods over its runs, walks
against baselines: that pooled ratio is the ratio target's verdict, and its p the weight.

``--alongside`` (a diagnostic, not a target): during each demo one stall monitor per CPU
(tests/machine_stall.py, SCHED_FIFO 99 above the cycle's priority, pinned to its CPU, waking at the
demo's rate) reports each of its wake-ups late by half a period or more; the table then says how
many of the wire's SYNC periods over 150 % overlap such a stall of the machine on some CPU (the
machine held every thread there, whatever our code did), and how many had none (the cycle was
late on its own: its work, the GIL, its place in the scheduler).

``--beside S`` (a diagnostic, not a target): from the walk's start the baseline's empty loop runs
S seconds beside the walk, at SCHED_FIFO 10 above the demo's cycle thread (its realtime.priority),
above every thread of the walk, so that none of them can delay it: what this machine gives a
periodic thread while the graph runs on it (the kernel's non-preemptible work, the VM), which the
baseline after the walk does not see. Printed with the wire's long periods over the loop's span
and their ratio to the loop's, and pooled over ``--repeat``'s runs. S must be shorter than the walk
(40 strides walk about a minute); the table says when it was not.

``--sched-trace`` (a diagnostic, root): the kernel's scheduler trace over each walk
(benchmarks/sched_trace.py) says of each SYNC period over 150 % what the cycle thread did past its
missed deadline: ran (its own work), waited for a CPU (and who held it), or slept while another
thread of its process ran (the GIL: priority inversion no priority helps).

    benchmarks/control_cycle.py --scenarios 500,load,freeze --strides 8 --json out/control_cycle.json \\
        [--repeat 1] [--demo .venv/bin/exo-demo] [--priority 50] [--out out/control_cycle] [--alongside] \\
        [--sched-trace] [--beside 30]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import random
import shlex
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import scipy.stats

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))
import can_wire  # noqa: E402
from machine_stall import MachineStalls  # noqa: E402
import sched_trace  # noqa: E402
from exo_common import leave_realtime  # noqa: E402

SCENARIOS = {   # name -> (rate Hz, buses, load, freezes)
    "500": (500.0, 1, False, False),
    "1000x2": (1000.0, 2, False, False),
    "load": (500.0, 1, True, False),
    "freeze": (500.0, 1, False, True),
}
TRACKING_RMS_MAX_DEG = 2.0
ORDER_MIN = 0.999
LATENCY_P99_MAX_MS = 1.0
RATIO_MAX = 2.0
BESIDE_ABOVE = 10   # --beside's loop: this much above the cycle thread's SCHED_FIFO priority (realtime.priority)
CLK_TCK = os.sysconf("SC_CLK_TCK")


# ---------------------------------------------------------------------------------------------
# processes

def _stat(pid: int) -> tuple[int, float] | None:
    """(parent pid, user + system CPU s) of a process from /proc, None if it is gone."""
    try:
        rest = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return int(rest[1]), (int(rest[11]) + int(rest[12])) / CLK_TCK


def _name(pid: int) -> str:
    """The program a process runs: the first argv entry that is not an interpreter or ``nice``."""
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return "?"
    args = [a.decode(errors="replace") for a in argv]
    for i, a in enumerate(args):
        base = os.path.basename(a)
        if base == "-m" and i + 1 < len(args):   # python -m package.module: the module
            return args[i + 1].rsplit(".", 1)[-1]
        if base == "-c" and i + 2 < len(args):   # exo_common.object_host: python -c CODE NAME ...
            return f"{args[i + 2]} process"
        if base and not base.startswith("python") and base not in ("nice", "-n", "10", "env"):
            return base
    return "?"


def descendants(root: int) -> list[int]:
    parent = {}
    for d in os.listdir("/proc"):
        if d.isdigit() and (s := _stat(int(d))) is not None:
            parent[int(d)] = s[0]
    out, todo = [], [root]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out += kids
        todo += kids
    return out


GRAPH_PROGRAMS = ("exo-demo", "control_process", "can_driver_node", "controller_node", "model_node",
                  "recorder", "exo-monitor", "panel_node", "module_emulator", "cycle process",
                  "can_log", "monitor_relay")


def stray_processes(mine: int) -> list[str]:
    """What would spoil the figures, outside ``mine`` and its descendants: processes of the graph
    (an earlier run's: its cycle at SCHED_FIFO) and any user process with a SCHED_FIFO / RR
    thread (kernel threads, which have no argv, are the machine's). One line each."""
    ours = {mine, *descendants(mine)}
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit() or int(d) in ours:
            continue
        pid = int(d)
        try:
            if not Path(f"/proc/{pid}/cmdline").read_bytes():
                continue   # a kernel thread
        except OSError:   # ended meanwhile
            continue
        realtime = leave_realtime.realtime_threads(pid)
        name = _name(pid)
        if name in GRAPH_PROGRAMS or realtime:
            out.append(f"pid {pid} {name}" + (f" ({len(realtime)} SCHED_FIFO/RR thread(s))" if realtime else ""))
    return out


def cpu_snapshot(root: int) -> dict[int, tuple[str, float]]:
    """pid -> (program, CPU s) of ``root`` and its descendants."""
    out = {}
    for pid in [root] + descendants(root):
        s = _stat(pid)
        if s is not None:
            out[pid] = (_name(pid), s[1])
    return out


def cpu_between(a: dict, b: dict, wall_s: float, root: int) -> dict:
    """CPU share (CPU s / wall s) per program over two snapshots; ``graph`` = every descendant
    of the demo (its nodes), ``demo`` = the demo's own process (its probe)."""
    per = {}
    for pid, (name, cpu1) in b.items():
        if pid in a:
            key = "exo-demo (probe)" if pid == root else name
            per[key] = per.get(key, 0.0) + (cpu1 - a[pid][1]) / wall_s
    graph = sum(v for k, v in per.items() if k != "exo-demo (probe)")
    return {"wall_s": wall_s, "per_process": per, "graph": graph, "graph_and_probe": sum(per.values())}


def summary_cpu(s: dict) -> dict | None:
    """summary.json's ``cpu`` (per process CPU s and wall s; its shape not fixed yet) -> CPU shares
    per process and their sum; None if absent; the raw value if its shape is not understood."""
    cpu = s.get("cpu")
    if cpu is None:
        return None
    try:
        wall_all = cpu.get("wall_s") if isinstance(cpu, dict) else None
        procs = cpu.get("processes", cpu) if isinstance(cpu, dict) else cpu
        per = {}
        for name, v in procs.items():
            if name == "wall_s":
                continue
            if isinstance(v, dict):
                c = v.get("cpu_s", v.get("cpu"))
                w = v.get("wall_s", v.get("wall", wall_all))
            elif isinstance(v, (list, tuple)):
                c, w = v[0], v[1]
            else:
                c, w = v, wall_all
            per[name] = float(c) / float(w)
        return {"per_process": per, "graph": sum(per.values())}
    except (AttributeError, TypeError, ValueError, IndexError, ZeroDivisionError):
        return {"raw": cpu}


def busy_loops(n: int) -> list[subprocess.Popen]:
    """``n`` processes spinning at this process's scheduling priority, process i on core i mod N."""
    cores = sorted(os.sched_getaffinity(0))
    code = "import os,sys; os.sched_setaffinity(0, {int(sys.argv[1])})\nwhile True: pass"
    return [subprocess.Popen([sys.executable, "-c", code, str(cores[i % len(cores)])]) for i in range(n)]


def stop(procs):
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGCONT)
            p.terminate()
    for p in procs:
        try:
            p.wait(5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


class Freezer(threading.Thread):
    """Stops each target pid for ``hold_s`` in turn, ``times`` each, one every ``every_s`` / number
    of targets; records each stop's real duration (s)."""

    def __init__(self, targets: dict[str, int], times: int, hold_s: float, every_s: float):
        super().__init__(daemon=True)
        self.targets, self.times, self.hold_s, self.every_s = targets, times, hold_s, every_s
        self.done = {n: [] for n in targets}
        self.events: list[tuple[str, float, float]] = []   # (target, epoch s of SIGSTOP, of SIGCONT)
        self.halt = threading.Event()

    def run(self):
        t0 = time.monotonic()
        step = self.every_s / len(self.targets)
        k = 0
        for r in range(self.times):
            for name, pid in self.targets.items():
                if self.halt.wait(max(0.0, t0 + k * step - time.monotonic())):
                    return
                k += 1
                try:
                    os.kill(pid, signal.SIGSTOP)
                except ProcessLookupError:
                    continue   # gone (the graph stopping): counted as not done
                a, epoch = time.monotonic(), time.time()
                try:
                    time.sleep(self.hold_s)
                finally:
                    os.kill(pid, signal.SIGCONT)
                self.done[name].append(time.monotonic() - a)
                self.events.append((name, epoch, time.time()))


# ---------------------------------------------------------------------------------------------
# one scenario

def demo_has_buses(demo: list[str], env: dict) -> bool:
    r = subprocess.run(demo + ["--help"], env=env, capture_output=True, text=True, timeout=120)
    return "--buses" in r.stdout


def run_demo(demo: list[str], rate: float, buses: int, strides: int, out: Path, env: dict,
             freeze: dict | None, trace: sched_trace.SchedTrace | None = None, beside: list | None = None) -> dict:
    """The demo as a child (stdout to out/demo.out); CPU snapshots at the walk's start and at its
    last stride; with ``freeze`` (times, hold_s, every_s) the Freezer runs from the walk's start;
    ``trace`` records from the walk's start to its last stride (its text in res["sched_trace"],
    read after the demo); ``beside`` (empty_loop.py's arguments) runs from the walk's start (its
    result in res["beside"])."""
    out.mkdir(parents=True, exist_ok=True)
    argv = demo + ["--rate", f"{rate:g}", "--strides", str(strides), "--out", str(out)]
    if buses > 1:
        argv += ["--buses", str(buses)]
    monitor = None
    if freeze:
        mon = Path(demo[0]).parent / "exo-monitor"
        monitor = subprocess.Popen([str(mon)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    print(f"[control_cycle] {' '.join(shlex.quote(a) for a in argv)}  (ROS_DOMAIN_ID {env['ROS_DOMAIN_ID']})",
          flush=True)
    t_start = time.time()
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
    res = {"argv": argv, "walk": None, "cpu": None, "freezes": None, "trace": trace, "beside_args": beside}
    try:
        _follow(proc, out, strides, freeze, monitor, res)
    finally:   # also on Ctrl-C: nothing left stopped, no demo left running
        if res.get("freezer"):
            res["freezer"].halt.set()
            res["freezer"].join()
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        res["returncode"] = proc.wait()
        if monitor:
            stop([monitor])
        if res.get("beside_proc"):
            try:
                res["beside"] = _loop_result(*res.pop("beside_proc"))
            except RuntimeError as exc:   # e.g. Ctrl-C reached the loop too
                res["beside_error"] = str(exc)
            else:   # how long it ran past the walk's last stride (None: the walk did not finish)
                end = res["beside"]["span_epoch"][1] if res["beside"]["span_epoch"] else math.inf
                res["beside"]["outlasted_walk_s"] = max(0.0, end - res["walk"][1]) if res["walk"] else None
        if trace is not None:
            res["sched_trace"] = trace.collect()
    freezer = res.pop("freezer", None)
    res.pop("trace")
    res.pop("beside_args")
    res["duration_s"] = time.time() - t_start
    if freezer:
        res["freezes"] = {n: {"count": len(v), "mean_s": sum(v) / len(v) if v else math.nan}
                          for n, v in freezer.done.items()}
        res["freeze_events"] = freezer.events
    summ = out / "summary.json"
    res["summary"] = json.loads(summ.read_text()) if summ.exists() else None
    return res


def _follow(proc, out: Path, strides: int, freeze, monitor, res: dict) -> None:
    """Copy the demo's output to out/demo.out; at its "walking" line a CPU snapshot (and the
    Freezer started), at its last stride the second snapshot (and the Freezer halted)."""
    snap0 = None
    last = f"{strides:3d}/{strides}"
    with open(out / "demo.out", "w") as log:
        for text in proc.stdout:
            log.write(text)
            if "walking" in text and snap0 is None:
                snap0 = (time.time(), time.monotonic(), cpu_snapshot(proc.pid))
                if res["beside_args"]:
                    res["beside_proc"] = _start_loop(res["beside_args"])
                if res["trace"] is not None:
                    res["trace"].tasks({p: n for p, (n, _) in snap0[2].items()})
                    res["trace"].start()
                if freeze:
                    kids = {_name(p): p for p in descendants(proc.pid)}
                    targets = {n: kids[n] for n in ("recorder", "model_node") if n in kids}
                    targets["exo-monitor"] = monitor.pid
                    res["freeze_targets"] = sorted(targets)
                    res["freezer"] = Freezer(targets, *freeze)
                    res["freezer"].start()
            if snap0 is not None and f"stride {last}" in text and res["walk"] is None:
                snap1 = cpu_snapshot(proc.pid)
                if res["trace"] is not None:
                    res["trace"].tasks({p: n for p, (n, _) in snap1.items()})
                    res["trace"].stop()
                res["walk"] = [snap0[0], time.time()]
                res["cpu"] = cpu_between(snap0[2], snap1, time.monotonic() - snap0[1], proc.pid)
                if res.get("freezer"):
                    res["freezer"].halt.set()


def scenario(name: str, a, env: dict, has_buses: bool, folder: str | None = None) -> dict:
    """One scenario's walk and baseline; its files in ``a.out / folder`` (default: its name)."""
    rate, buses, load, freeze = SCENARIOS[name]
    folder = folder or name
    out = a.out / folder
    if buses > 1 and not has_buses:
        return {"name": name, "skipped": "this demo has no --buses option"}
    loads = busy_loops(2) if load else []
    monitors = {}
    try:
        time.sleep(0.5 if load else 0.0)
        if a.alongside:
            monitors = {cpu: MachineStalls(threshold_s=1.5 / rate, period_s=1.0 / rate, cpu=cpu)
                        for cpu in sorted(os.sched_getaffinity(0))}
        trace = sched_trace.SchedTrace(out) if a.sched_trace else None
        if trace is not None:
            trace.prepare()   # before the demo: the buffer's allocation stalls the machine
        beside = loop_args(rate, a.beside, a.beside_priority, a.cpu_latency_us) if a.beside else None
        d = run_demo(a.demo, rate, buses, a.freeze_strides if freeze else a.strides, out, env,
                     (a.freezes, a.freeze_s, a.freeze_every) if freeze else None, trace, beside)
        for m in monitors.values():
            m.close()
        r = {"name": name, "folder": folder, "rate_hz": rate, "buses": buses, "load": load,
             "freeze": freeze, "demo": d}
        log = out / "can.log"
        try:
            r["wire"] = can_wire.analyse(log, nominal_s=1.0 / rate)
        except ValueError as exc:
            r["wire_error"] = str(exc)
            return r
        text = d.pop("sched_trace", None)
        beside_span = (d.get("beside") or {}).get("span_epoch")
        if text or monitors or d.get("freeze_events") or beside_span:   # the log's SYNCs, read once (long: seconds)
            syncs = can_wire.read_log(log, keep=lambda f: f.can_id == can_wire.SYNC)
        if beside_span:   # the wire's periods while the loop ran, to set against the loop's
            r["beside_wire"] = can_wire.sync_periods(syncs, 1.0 / rate, beside_span)
        if text:
            first = min(f.channel for f in syncs)   # one cycle thread sends SYNC on every bus
            r["sched"] = sched_trace.analyse(trace, text, [f.t for f in syncs if f.channel == first], 1.0 / rate)
        if monitors or d.get("freeze_events"):
            long = can_wire.long_sync_periods(syncs, 1.0 / rate, 1.5, r["wire"]["span"])
            if monitors:
                r["alongside"] = alongside(long, r["wire"]["span"], monitors)
            if d.get("freeze_events"):
                r["freeze_timing"] = freeze_timing(long, d["freeze_events"])
        secs = r["wire"]["span"][1] - r["wire"]["span"][0]
        print(f"[control_cycle] {name}: baseline empty loop {rate:g} Hz, {secs:.1f} s"
              + (" under the same load" if load else ""), flush=True)
        r["baseline"] = run_baseline(rate, secs, a.priority, a.cpu_latency_us)
    finally:
        stop(loads)
        for m in monitors.values():
            m.close()
    r["targets"] = judge(r)
    return r


def alongside(long: dict, span, monitors: dict) -> dict:
    """The wire's SYNC periods over 150 % (``long``: can_wire.long_sync_periods) against the
    per-CPU stall monitors (``--alongside``)."""
    per_cpu = {cpu: m.stalls(*span) for cpu, m in monitors.items()}
    out = {"policy": next(iter(monitors.values())).policy,
           "cpu_stalls": {cpu: {"n": len(st), "max_ms": 1e3 * max((g for _, g in st), default=0.0)}
                          for cpu, st in per_cpu.items()},
           "wire": {}}
    for ch, periods in long.items():
        hit = [any(m.stalls(t, t + g) for m in monitors.values()) for t, g in periods]
        out["wire"][ch] = {"over_150": len(periods), "with_machine_stall": sum(hit),
                           "alone": [(round(t, 4), round(1e3 * g, 2)) for (t, g), h in zip(periods, hit) if not h]}
    return out


AFTER_RESUME_S = 0.05   # a long period that begins this soon after a SIGCONT counts as the resume's


def freeze_timing(long: dict, events) -> dict:
    """Where the wire's SYNC periods over 150 % (``long``: can_wire.long_sync_periods) fall against
    the freezes: during a target's stop, within AFTER_RESUME_S after its SIGCONT, or at neither (a
    diagnostic of the freeze scenario)."""
    out = {}
    for ch, periods in long.items():
        where: dict[str, int] = {}
        for t, g in periods:
            at = "neither"
            for name, stop_t, cont_t in events:
                if stop_t <= t + g and t <= cont_t:
                    at = f"during {name}'s stop"
                    break
                if cont_t < t <= cont_t + AFTER_RESUME_S:
                    at = f"after {name}'s resume"
                    break
            where[at] = where.get(at, 0) + 1
        out[ch] = {"over_150": len(periods), "where": where}
    return out


def demo_realtime(name: str) -> int:
    """A ``realtime.*`` setting of the demo's cycle process (the simulation profile's over the
    driver's file): ``cpu_latency_us``, the CPU latency request it holds; ``priority``, the cycle
    thread's SCHED_FIFO priority."""
    from exo_can_driver import config
    from exo_common import profile
    key = f"realtime.{name}"
    return int(profile.load("simulation").parameters("control_process", only=[key]).get(
        key, config.raw()["realtime"][name]))


def loop_args(rate: float, seconds: float, priority: int, cpu_latency_us: int) -> list[str]:
    return ["--rate", f"{rate:g}", "--seconds", f"{seconds:.3f}", "--priority", str(priority),
            "--cpu-latency-us", str(cpu_latency_us)]


def _start_loop(args: list[str]) -> tuple[subprocess.Popen, Path]:
    """benchmarks/empty_loop.py in its own process (its scheduling policy stays its own)."""
    out = Path(os.environ.get("TMPDIR", "/tmp")) / f"empty_loop_{os.getpid()}_{time.monotonic_ns()}.json"
    script = ROOT / "benchmarks" / "empty_loop.py"
    return subprocess.Popen([sys.executable, str(script), *args, "--json", str(out)]), out


def _loop_result(proc: subprocess.Popen, out: Path) -> dict:
    ok = proc.wait() == 0 and out.exists()
    r = json.loads(out.read_text()) if ok else None
    out.unlink(missing_ok=True)
    if r is None:
        raise RuntimeError(f"benchmarks/empty_loop.py failed (exit {proc.returncode})")
    return r


def run_baseline(rate: float, seconds: float, priority: int, cpu_latency_us: int) -> dict:
    """The empty loop in its own process, to its end."""
    return _loop_result(*_start_loop(loop_args(rate, seconds, priority, cpu_latency_us)))


# ---------------------------------------------------------------------------------------------
# targets

def _ratio(x: float, base: float) -> float:
    if x == 0:
        return 0.0
    return x / base if base > 0 else math.inf


def excess_p(count: int, n: int, base_count: int, base_n: int, ratio: float = RATIO_MAX) -> float:
    """How likely ``count`` or more long periods of ``n`` are when the wire's true rate is just
    ``ratio`` x the baseline's (``base_count`` of ``base_n``): the one-sided exact test of two Poisson
    rates, conditional on the sum (count | count + base_count ~ Binomial(sum, p0), p0 = ratio n /
    (ratio n + base_n)). Small (< 0.05): the wire's excess over the target is not chance. Near 1:
    the counts say nothing against the target -- with a handful of long periods in a walk, one
    period more or fewer flips the ratio's verdict, and this says how much that verdict weighs.
    NaN when either side has no period measured."""
    if base_n <= 0 or n <= 0:
        return math.nan   # nothing measured to weigh
    total = count + base_count
    if count == 0:
        return 1.0
    return float(scipy.stats.binom.sf(count - 1, total, ratio * n / (ratio * n + base_n)))


def judge(r: dict) -> list[dict]:
    """[{target, channel, value, baseline, ratio, limit, ok}] for one scenario."""
    w, base = r["wire"], r["baseline"]["periods"]
    out = []
    for ch, s in w["sync"].items():
        out.append({"target": "SYNC periods < 80 %", "channel": ch, "value": s["under_80"], "limit": "0",
                    "baseline": base["under_80"], "ok": s["under_80"] == 0})
        for k, label in (("over_150", "> 150 %"), ("over_300", "> 300 %")):
            out.append({"target": f"SYNC periods {label}", "channel": ch, "value": s[k + "_frac"],
                        "baseline": base[k + "_frac"], "limit": f"<= {RATIO_MAX:g} x baseline",
                        **ratio_target(s[k], s["n"], base[k], base["n"])})
    if r["freeze"]:
        return out
    for ch, o in w["order"].items():
        out.append({"target": "cycles in order", "channel": ch, "value": o["fraction"],
                    "limit": f">= {100 * ORDER_MIN:g} %", "ok": o["fraction"] >= ORDER_MIN})
    for ch, lat in w["tpdo_to_rpdo"].items():
        out.append({"target": "last TPDO1 -> first RPDO1 p99 ms", "channel": ch, "value": lat["p99_ms"],
                    "limit": f"< {LATENCY_P99_MAX_MS:g} ms", "ok": lat["p99_ms"] < LATENCY_P99_MAX_MS})
    s = r["demo"]["summary"] or {}
    exp = s.get("expired_command_cycles")
    out.append({"target": "expired command module-cycles", "channel": "", "value": exp, "limit": "0",
                "ok": exp == 0})
    rms = s.get("tracking_rms_deg") or {}
    out.append({"target": "tracking RMS deg (worst joint)", "channel": max(rms, key=rms.get) if rms else "",
                "value": max(rms.values()) if rms else None, "limit": f"< {TRACKING_RMS_MAX_DEG:g} every joint",
                "ok": bool(rms) and all(v < TRACKING_RMS_MAX_DEG for v in rms.values())})
    return out


def ratio_target(count: int, n: int, base_count: int, base_n: int) -> dict:
    """A ratio target from its counts: ``count`` long periods of ``n`` against the baseline's
    ``base_count`` of ``base_n``; the ratio of the fractions (NaN where nothing was measured), the
    verdict and its weight (excess_p)."""
    ratio = _ratio(count / n if n else math.nan, base_count / base_n if base_n else math.nan)
    return {"count": count, "n": n, "baseline_count": base_count, "baseline_n": base_n, "ratio": ratio,
            "ok": ratio <= RATIO_MAX, "excess_p": excess_p(count, n, base_count, base_n)}


def pooled(results: list[dict]) -> list[dict]:
    """The ratio targets of each scenario run more than once, over its runs: long periods and
    periods summed, walks against their baselines; ratio, verdict and excess_p of the sums."""
    sums: dict[tuple, dict] = {}
    for r in results:
        for t in r.get("targets", []):
            if "excess_p" not in t:
                continue
            p = sums.setdefault((r["name"], t["target"], t["channel"]), {
                "scenario": r["name"], "target": t["target"], "channel": t["channel"], "runs": 0,
                "count": 0, "n": 0, "baseline_count": 0, "baseline_n": 0})
            p["runs"] += 1
            for k in ("count", "n", "baseline_count", "baseline_n"):
                p[k] += t[k]
    return [{**p, **ratio_target(p["count"], p["n"], p["baseline_count"], p["baseline_n"])}
            for p in sums.values() if p["runs"] >= 2]


def pooled_beside(results: list[dict]) -> list[dict]:
    """``--beside`` over the runs of each scenario run more than once (a diagnostic): per channel,
    the wire's periods (``n``) and those over 150 % and over 300 % while the loop ran, summed,
    against the loop's beside the walks, and the ratios of their fractions."""
    keys = ("n", "over_150", "over_300")
    sums: dict[str, dict] = {}
    for r in results:
        b = (r.get("demo") or {}).get("beside")
        if not b or not r.get("beside_wire"):
            continue
        p = sums.setdefault(r["name"], {"runs": 0, "beside": dict.fromkeys(keys, 0), "wire": {}})
        p["runs"] += 1
        for k in keys:
            p["beside"][k] += b["periods"][k]
        for ch, st in r["beside_wire"].items():
            w = p["wire"].setdefault(ch, dict.fromkeys(keys, 0))
            for k in keys:
                w[k] += st[k]
    out = []
    for name, p in sums.items():
        if p["runs"] < 2:
            continue
        b = p["beside"]
        for ch, w in p["wire"].items():
            out.append({"scenario": name, "channel": ch, "runs": p["runs"], "wire": w, "beside": b, **{
                f"ratio_{k}": _ratio(w[k] / w["n"], b[k] / b["n"]) if w["n"] and b["n"] else None
                for k in ("over_150", "over_300")}})
    return out


def pooled_beside_table(pools: list[dict]) -> str:
    return "\n".join(
        f"   {p['scenario']:>8s} beside the walks [{p['channel']}]: " + "; ".join(
            f"> {lim} % {p['wire'][k]} of {p['wire']['n']} against {p['beside'][k]} of {p['beside']['n']}, ratio "
            + _f(p[f"ratio_{k}"], "{:.2f}") for lim, k in (("150", "over_150"), ("300", "over_300")))
        + f" over {p['runs']} runs (a diagnostic)" for p in pools)


def verdict(results: list[dict], pools: list[dict]) -> bool:
    """Every target met: each run's, but for a scenario run more than once its pooled ratios
    instead of each run's (a run's handful of long periods weighs little: excess_p)."""
    pooled_keys = {(p["scenario"], p["target"], p["channel"]) for p in pools}
    judged = [t["ok"] for r in results for t in r.get("targets", [])
              if (r["name"], t["target"], t["channel"]) not in pooled_keys] + [p["ok"] for p in pools]
    return bool(judged) and all(judged)


def pooled_table(pools: list[dict]) -> str:
    L = []
    for p in pools:
        L.append(f"   {p['scenario']:>8s} {p['target']:22s}{p['channel']:>6s}: {p['count']} of {p['n']} against "
                 f"{p['baseline_count']} of {p['baseline_n']} over {p['runs']} runs, ratio {_f(p['ratio'], '{:.2f}')}"
                 f", p {p['excess_p']:.2g}: {'PASS' if p['ok'] else 'FAIL'}")
    return "\n".join(["", f"== pooled over the runs (the ratio targets' verdict; <= {RATIO_MAX:g} x baseline)"] + L)


# ---------------------------------------------------------------------------------------------
# the table

def _f(v, fmt="{:.3g}"):
    if v is None:
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return fmt.format(v) if isinstance(v, (int, float)) else str(v)


def _pct(v):
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:.3f} %"


def table(results: list[dict]) -> str:
    L = []
    for r in results:
        L.append("")
        if r.get("skipped"):
            L.append(f"== {r['name']}: skipped ({r['skipped']})")
            continue
        d = r["demo"]
        L.append(f"== {r.get('folder', r['name'])}: {r['rate_hz']:g} Hz, {r['buses']} bus(es)"
                 + (", 2 busy loops" if r["load"] else "") + (", freezes" if r["freeze"] else "")
                 + f"; demo exit {d['returncode']}, {d['duration_s']:.0f} s")
        if r.get("left_behind"):
            L.append(f"   LEFT BEHIND by the demo (the scenarios after it shared the machine with them): "
                     f"{'; '.join(r['left_behind'])}")
        if "wire_error" in r:
            L.append(f"   wire: {r['wire_error']}")
            continue
        w, b = r["wire"], r["baseline"]
        bp = b["periods"]
        L.append(f"   span judged {w['span'][1] - w['span'][0]:.1f} s (every module answering SYNC); "
                 f"baseline {b['policy']}, cpu latency {b.get('cpu_latency', 'off')}"
                 + (f" ({b['refused']})" if b["refused"] else ""))
        L.append(f"   {'':34s}{'channel':>10s}{'wire':>18s}{'baseline':>16s}{'ratio':>8s}  {'target':22s}result")
        for t in r["targets"]:
            val = t["value"]
            if t["target"].startswith("SYNC periods >"):
                vs, bs = f"{_pct(val)} ({t['count']})", f"{_pct(t['baseline'])} ({t['baseline_count']})"
            elif t["target"] == "cycles in order":
                vs, bs = _pct(val), ""
            else:
                vs, bs = _f(val, "{:.4g}"), _f(t.get("baseline"), "{:.4g}")
            L.append(f"   {t['target']:34s}{t['channel']:>10s}{vs:>18s}{bs:>16s}{_f(t.get('ratio'), '{:.2f}'):>8s}  "
                     f"{t['limit']:22s}{'PASS' if t['ok'] else 'FAIL'}")
        ev = [f"{t['target'].removeprefix('SYNC periods ')} [{t['channel']}] p = {t['excess_p']:.2g}"
              for t in r["targets"] if "excess_p" in t]
        if ev:
            L.append(f"   against the ratio target, p (the wire's rate just {RATIO_MAX:g} x the baseline's, "
                     f"excess_p): {'; '.join(ev)}")
        for ch, s in w["sync"].items():
            L.append(f"   SYNC period p50/p99/max ms [{ch}]: {s['p50_ms']:.3f} / {s['p99_ms']:.3f} / {s['max_ms']:.2f}"
                     f" ({s['n']} periods); baseline {bp['p50_ms']:.3f} / {bp['p99_ms']:.3f} / {bp['max_ms']:.2f}"
                     f" ({bp['n']}); min {s['min_ms']:.3f} vs {bp['min_ms']:.3f}")
        for ch, o in w["order"].items():
            lat, lag, bl = w["tpdo_to_rpdo"][ch], w["tpdo1_lag"][ch]["last"], w["bus_load"][ch]
            L.append(f"   [{ch}] cycles {o['cycles']}: missing TPDO1 {o['missing_tpdo1']}, missing RPDO1 "
                     f"{o['missing_rpdo1']}, duplicate {o['duplicate']}, RPDO1 before a TPDO1 {o['rpdo_before_tpdo']}")
            L.append(f"   [{ch}] TPDO1 -> RPDO1 p50/p99/max {lat['p50_ms']:.3f} / {lat['p99_ms']:.3f} / "
                     f"{lat['max_ms']:.2f} ms (after the next SYNC: {lat['after_next_sync']} of {lat['n']}); "
                     f"last TPDO1 after SYNC p50/p99/max {lag['p50_ms']:.3f} / {lag['p99_ms']:.3f} / {lag['max_ms']:.2f} ms")
            L.append(f"   [{ch}] bus load mean/p99/max {100 * bl['mean']:.1f} / {100 * bl['p99']:.1f} / "
                     f"{100 * bl['max']:.1f} % (0.1 s windows)")
        m = w["monotonic"]
        L.append(f"   log timestamps: {m['lines']} lines, {m['backward']} steps back (max {m['max_backward_ms']:.3f} ms),"
                 f" {m['equal']} repeated stamps")
        s = d["summary"] or {}
        if s:
            rms = s.get("tracking_rms_deg", {})
            L.append("   summary: tracking RMS deg " + ", ".join(f"{j} {v:.2f}" for j, v in rms.items())
                     + f"; expired {s.get('expired_command_cycles')}; cycles skipped {s.get('cycles_skipped')}; "
                     f"faults {len(s.get('faults', []))}")
        else:
            L.append("   summary: none (the demo wrote no summary.json)")
        c = d["cpu"]
        if c:
            per = ", ".join(f"{k} {v:.2f}" for k, v in sorted(c["per_process"].items(), key=lambda kv: -kv[1]))
            L.append(f"   CPU over the walk ({c['wall_s']:.1f} s, /proc): graph {c['graph']:.2f} cores "
                     f"(+ probe: {c['graph_and_probe']:.2f}); {per}")
        sc = summary_cpu(s)
        if sc is None:
            L.append("   CPU from summary.json: absent (this demo writes no `cpu`)")
        elif "raw" in sc:
            L.append(f"   CPU from summary.json (shape not understood): {json.dumps(sc['raw'])[:200]}")
        else:
            L.append(f"   CPU from summary.json: graph {sc['graph']:.2f} cores; "
                     + ", ".join(f"{k} {v:.2f}" for k, v in sc["per_process"].items()))
        if d.get("beside"):
            L.append(beside_line(d["beside"], r.get("beside_wire") or {}))
        elif d.get("beside_error"):
            L.append(f"   beside the walk: no figures ({d['beside_error']})")
        if r.get("alongside"):
            al = r["alongside"]
            cpus = ", ".join(f"cpu{c} {v['n']} (max {v['max_ms']:.1f} ms)" for c, v in al["cpu_stalls"].items())
            L.append(f"   alongside ({al['policy']}, late by half a period or more): {cpus}")
            for ch, v in al["wire"].items():
                alone = ", ".join(f"{g:.1f} ms" for _, g in v["alone"][:12])
                L.append(f"   [{ch}] SYNC periods over 150 %: {v['over_150']}, of them with a machine stall "
                         f"on some CPU {v['with_machine_stall']}; without one: {alone or 'none'}")
        for ch, v in (r.get("freeze_timing") or {}).items():
            L.append(f"   [{ch}] SYNC periods over 150 % against the freezes ({v['over_150']}): "
                     + ", ".join(f"{k} {n}" for k, n in sorted(v["where"].items())))
        if r.get("sched"):
            L.append(sched_trace.report(r["sched"]))
        if d.get("freezes"):
            L.append("   freezes: " + ", ".join(f"{n} {v['count']} x {v['mean_s']:.3f} s" for n, v in d["freezes"].items()))
    return "\n".join(L)


def beside_line(b: dict, sync: dict) -> str:
    """``--beside``'s figures, and the wire's fractions of periods over 150 % and 300 % while the
    loop ran (``sync``: can_wire.sync_periods over the loop's span) against its."""
    p = b["periods"]
    ratios = "; ".join(f"[{ch}] {s['over_150']} / {s['over_300']} of {s['n']}, ratio "
                       f"{_f(_ratio(s['over_150_frac'], p['over_150_frac']), '{:.2f}')} / "
                       f"{_f(_ratio(s['over_300_frac'], p['over_300_frac']), '{:.2f}')}" for ch, s in sync.items())
    late = b.get("outlasted_walk_s")
    return (f"   beside the walk (a diagnostic): empty loop {b['rate_hz']:g} Hz {b['policy']}, {b['seconds']:.0f} s "
            f"from the walk's start: > 150 % / 300 % {p['over_150']} / {p['over_300']} of {p['n']}, max "
            f"{p['max_ms']:.2f} ms; the wire meanwhile: {ratios or 'no SYNC'}"
            + ("; the walk did not finish" if late is None else
               f"; ran {late:.1f} s past the walk's last stride (give a shorter --beside)" if late > 0 else ""))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", default="500,1000x2,load,freeze",
                    help=f"comma-separated, of {', '.join(SCENARIOS)}")
    ap.add_argument("--strides", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=1,
                    help="run the scenarios this many times in turn; the ratio targets pooled over the runs")
    ap.add_argument("--freeze-strides", type=int, default=None,
                    help="strides of the freeze scenario (default: enough for the freezes at ~1.2 s a stride)")
    ap.add_argument("--freezes", type=int, default=50, help="stops of each frozen process")
    ap.add_argument("--freeze-s", type=float, default=0.3)
    ap.add_argument("--freeze-every", type=float, default=1.0, help="s between two stops of one process")
    ap.add_argument("--priority", type=int, default=50, help="SCHED_FIFO priority of the baseline (0: none)")
    ap.add_argument("--cpu-latency-us", type=int, default=None,
                    help="CPU latency request of the baseline (-1: none; default: the demo's)")
    ap.add_argument("--demo", default=str(ROOT / ".venv" / "bin" / "exo-demo"), help="the demo command")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "control_cycle")
    ap.add_argument("--json", type=Path, default=None, help="write every figure here")
    ap.add_argument("--alongside", action="store_true",
                    help="per-CPU stall monitors during each demo (a diagnostic: which long periods the machine made)")
    ap.add_argument("--beside", type=float, default=0.0, metavar="S",
                    help="an empty loop above the walk's priority for S s from its start (a diagnostic)")
    ap.add_argument("--sched-trace", action="store_true",
                    help="the kernel's scheduler trace of each walk (root): why each long SYNC period was long")
    a = ap.parse_args(argv)
    names = [s.strip() for s in a.scenarios.split(",") if s.strip()]
    bad = [n for n in names if n not in SCENARIOS]
    if bad:
        ap.error(f"unknown scenario(s) {', '.join(bad)}; known: {', '.join(SCENARIOS)}")
    if a.repeat < 1:
        ap.error("--repeat must be at least 1")
    if a.beside < 0:
        ap.error("--beside must be 0 (off) or a number of seconds")
    a.demo = shlex.split(a.demo)
    if not Path(a.demo[0]).exists():
        ap.error(f"no demo at {a.demo[0]} (give --demo)")
    if a.sched_trace:
        try:
            sched_trace.SchedTrace(a.out)
        except sched_trace.TraceError as exc:
            ap.error(str(exc))
    if a.cpu_latency_us is None:
        a.cpu_latency_us = demo_realtime("cpu_latency_us")
    a.beside_priority = min(99, demo_realtime("priority") + BESIDE_ABOVE)
    if a.freeze_strides is None:
        a.freeze_strides = max(a.strides, math.ceil(a.freezes * a.freeze_every / 1.2) + 3)
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = env.get("CONTROL_CYCLE_DOMAIN") or str(random.randint(1, 100))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    has_buses = demo_has_buses(a.demo, env) if any(SCENARIOS[n][1] > 1 for n in names) else False
    stray = stray_processes(os.getpid())
    if stray:
        raise SystemExit("control_cycle: other processes would share the machine with the walks: "
                         + "; ".join(stray) + ". End them (one stuck in the kernel at SCHED_FIFO: "
                         "`chrt -i -p 0 TID` for each of its threads) and run again")
    results = []
    for k, n in enumerate(names * a.repeat):
        results.append(scenario(n, a, env, has_buses, f"{n}.{k // len(names) + 1}" if a.repeat > 1 else n))
        left, end = stray_processes(os.getpid()), time.monotonic() + 10.0
        while left and time.monotonic() < end:   # the graph's processes end after the demo's own
            time.sleep(0.5)
            left = stray_processes(os.getpid())
        if left:   # the demo left them behind: the next scenarios' figures would be theirs too
            results[-1]["left_behind"] = left
            print(f"[control_cycle] {n}: the demo left processes behind: {'; '.join(left)}", flush=True)
    pools = pooled(results)
    print(table(results))
    beside_pooled = pooled_beside(results)
    if pools:
        print(pooled_table(pools))
    if beside_pooled:
        print(pooled_beside_table(beside_pooled))
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({"runs": results, "pooled": pools, "pooled_beside": beside_pooled}, indent=1,
                                     default=str))
        print(f"[control_cycle] figures in {a.json}")
    return 0 if verdict(results, pools) else 1


if __name__ == "__main__":
    sys.exit(main())
