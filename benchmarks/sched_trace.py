"""Why each long SYNC period was long: the kernel's scheduler trace of a walk against its CAN log.

Used by ``benchmarks/control_cycle.py --sched-trace`` (root; tracefs). During the walk the kernel
records every context switch and wake-up (tracefs ``sched/sched_switch``, ``sched/sched_wakeup``,
``trace_clock mono``); the CAN log's SYNC times (epoch s) are put on the same clock with the
epoch - monotonic offset read at both ends of the trace. For each SYNC period over 150 % of
nominal on the wire, the time from its missed deadline (the SYNC before + one period) to the
late SYNC is split by what the cycle thread (``can-cycle``: exo_common.os_thread names it for the
kernel) was doing:

- ``running``: its own work (its CPU time past the deadline);
- ``runnable``: woken or preempted, but another thread held the CPU (the one that ran, listed);
- ``asleep, own process ran``: blocked while another thread of its own process ran: waiting for
  the GIL (or a lock) that thread held -- priority inversion through the GIL, which no priority
  of the cycle thread can help;
- ``asleep, own process idle``: blocked with nothing of its process running (a wait of its own:
  frames, or the next deadline after a skipped cycle).

The threads that ran in the late spans are summed per process:thread (while it was runnable,
those on the CPU it was queued on), and the cycle thread's CPU time in a long period is compared
with its median over all periods (a cycle that is slow on its own). Over the whole trace, every
wait of the cycle thread for a CPU is measured, and for the long ones what held that CPU: a
thread of the walk, another process or a kernel thread (``other:`` and its name), or nothing (the
CPU idle: the virtual CPU itself was late to run). The tracing costs the kernel a few us per
switch; its ring buffer is allocated before the demo and read after it, because both stall the
machine (done at the walk's start and end they held SYNC 18-350 ms). The trace is kept in the
scenario's folder (sched_trace.txt, with sched_tasks.json: ``SchedTrace.load_tasks``).
"""
from __future__ import annotations

import bisect
import collections
import json
import math
import os
import re
import statistics
import subprocess
import time
from pathlib import Path
from types import SimpleNamespace

TRACEFS = Path("/sys/kernel/tracing")
CYCLE_THREAD = "can-cycle"
EVENTS = ("sched/sched_switch", "sched/sched_wakeup")
_SWITCH = re.compile(r"prev_comm=(.*) prev_pid=(\d+) prev_prio=(\d+) prev_state=(\S+) ==> "
                     r"next_comm=(.*) next_pid=(\d+) next_prio=(\d+)")
_WAKEUP = re.compile(r"comm=(.*) pid=(\d+) prio=(\d+)(?: target_cpu=(\d+))?")
_LINE = re.compile(r"\[(\d+)\]\s+\S+\s+([\d.]+): (sched_switch|sched_wakeup): (.*)")


class TraceError(RuntimeError):
    """No scheduler trace here: the one-line reason."""


def _write(name: str, value: str) -> None:
    (TRACEFS / name).write_text(value)


class SchedTrace:
    """The kernel's scheduler trace for one walk. Before the demo ``prepare()`` (the ring buffer's
    size and the events: resizing the buffer held SYNC 18-350 ms when it was done at the walk's
    start); at the walk's start ``start()``, at its end ``stop()`` (tracing on and off, nothing
    else); ``tasks(pids)`` while the walk runs (thread ids -> their process and name); after the
    demo ``collect()`` -> the trace's text (kept in a file; reading it costs the machine a second)
    and the buffer back to the kernel's default."""

    def __init__(self, out: Path, buffer_kb: int = 200_000):
        if os.geteuid() != 0:
            raise TraceError("--sched-trace needs root (tracefs)")
        if not (TRACEFS / "trace").exists():
            r = subprocess.run(["mount", "-t", "tracefs", "nodev", str(TRACEFS)], capture_output=True, text=True)
            if r.returncode or not (TRACEFS / "trace").exists():
                raise TraceError(f"no tracefs at {TRACEFS} (mount: {r.stderr.strip() or r.returncode})")
        self.out = out
        self.buffer_kb = buffer_kb
        self.offsets: list[float] = []
        self.names: dict[int, str] = {}   # tid -> "process:thread"
        self.pids: dict[int, int] = {}    # tid -> its process

    @staticmethod
    def _offset() -> float:
        return time.time() - time.monotonic()

    def prepare(self) -> None:
        _write("tracing_on", "0")
        _write("trace_clock", "mono")
        _write("buffer_size_kb", str(self.buffer_kb))
        _write("trace", "")
        for e in EVENTS:
            _write(f"events/{e}/enable", "1")

    def start(self) -> None:
        self.offsets.append(self._offset())
        _write("tracing_on", "1")

    def tasks(self, processes: dict[int, str]) -> None:
        """Note the threads of ``processes`` (pid -> program name) as they are now."""
        for pid, prog in processes.items():
            try:
                tids = os.listdir(f"/proc/{pid}/task")
            except OSError:
                continue
            for t in tids:
                try:
                    comm = Path(f"/proc/{pid}/task/{t}/comm").read_text().strip()
                except OSError:
                    continue
                self.names[int(t)] = f"{prog}:{comm}"
                self.pids[int(t)] = pid

    def stop(self) -> None:
        if len(self.offsets) == 1:
            _write("tracing_on", "0")
            self.offsets.append(self._offset())

    def collect(self) -> str:
        """The trace's text ("" if it never started); every setting back."""
        self.stop()
        text = (TRACEFS / "trace").read_text() if self.offsets else ""
        for e in EVENTS:
            _write(f"events/{e}/enable", "0")
        _write("trace", "")
        _write("buffer_size_kb", "1408")   # the kernel's default: the memory back
        if text:
            self.keep(text)
        return text

    def keep(self, text: str) -> None:
        """The trace's text in the scenario's folder, with what analyse reads of this object
        besides it, so that a kept trace can be read again later (``load_tasks``)."""
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "sched_trace.txt").write_text(text)
        (self.out / "sched_tasks.json").write_text(json.dumps(
            {"offset": self.offset, "names": self.names, "pids": self.pids}))

    @staticmethod
    def load_tasks(out: Path) -> SimpleNamespace:
        """The ``names``, ``pids`` and ``offset`` ``collect`` kept in ``out``, for ``analyse``."""
        d = json.loads((Path(out) / "sched_tasks.json").read_text())
        return SimpleNamespace(offset=d["offset"], names={int(k): v for k, v in d["names"].items()},
                               pids={int(k): v for k, v in d["pids"].items()})

    @property
    def offset(self) -> float:
        """Epoch - monotonic s over the trace (the mean of its two ends)."""
        return sum(self.offsets) / len(self.offsets)


def parse(text: str) -> list[tuple]:
    """(mono s, cpu, "sw", prev tid, prev state, next tid, next comm, prev comm) and
    (mono s, cpu, "wk", tid, the CPU it is woken on)."""
    ev = []
    for line in text.splitlines():
        m = _LINE.search(line)
        if not m:
            continue
        cpu, ts, kind, rest = int(m[1]), float(m[2]), m[3], m[4]
        if kind == "sched_switch":
            s = _SWITCH.search(rest)
            if s:
                ev.append((ts, cpu, "sw", int(s[2]), s[4], int(s[6]), s[5], s[1]))
        else:
            w = _WAKEUP.search(rest)
            if w:
                ev.append((ts, cpu, "wk", int(w[2]), int(w[4]) if w[4] else cpu))
    ev.sort(key=lambda e: e[0])
    return ev


def analyse(trace: SchedTrace, text: str, syncs_epoch: list[float], nominal_s: float, factor: float = 1.5,
            wait_s: float = 250e-6) -> dict:
    """The attribution above, from the trace's text and the SYNC send times (epoch s) of one
    channel; of ``trace`` only its ``names``, ``pids`` and ``offset`` are read. ``waits``: every
    wait of the cycle thread for a CPU over the whole trace (from its wake-up or preemption to its
    run), and of those over ``wait_s`` what held the CPU it waited for."""
    ev = parse(text)
    if not ev:
        return {"error": "the trace holds no scheduler event"}
    cycle = [t for t, n in trace.names.items() if n.endswith(":" + CYCLE_THREAD)]
    if not cycle:
        return {"error": f"no thread named {CYCLE_THREAD} among the walk's processes (exo_common.os_thread)"}
    cyc = cycle[-1]
    own = trace.pids.get(cyc)
    t0, t1 = ev[0][0], ev[-1][0]
    syncs = [t - trace.offset for t in syncs_epoch]
    syncs = [t for t in syncs if t0 < t < t1]
    # per CPU who ran from when to when (in time order: the ends too); the cycle thread's states,
    # each with the CPU it runs on or waits for: a wake-up names the CPU the task is queued on, and
    # on this 2-CPU machine a SCHED_FIFO task woken on a CPU that runs a normal task waits there
    # for it (the scheduler expects to preempt it at once), whatever the other CPU does
    segs: dict[int, list[tuple[float, float, int]]] = collections.defaultdict(list)
    running: dict[int, tuple[int, float]] = {}
    comm: dict[int, str] = {}
    state: list[tuple[float, str, int]] = []   # (from, "running" | "runnable" | "asleep", cpu)
    on_cpu = False
    for e in ev:
        ts, cpu = e[0], e[1]
        if e[2] == "sw":
            prev, prev_state, nxt = e[3], e[4], e[5]
            comm[nxt], comm[prev] = e[6], e[7]
            if cpu in running:
                segs[cpu].append((running[cpu][1], ts, running[cpu][0]))
            running[cpu] = (nxt, ts)
            if prev == cyc:
                on_cpu = False
                state.append((ts, "runnable" if prev_state.startswith("R") else "asleep", cpu))
            if nxt == cyc:
                on_cpu = True
                state.append((ts, "running", cpu))
        elif e[3] == cyc and not on_cpu:
            # a wake-up of a thread still on its CPU (woken between its futex call and the switch
            # away) changes nothing: it runs on
            state.append((ts, "runnable", e[4]))
    for cpu, (tid, since) in running.items():
        segs[cpu].append((since, t1, tid))
    ends = {cpu: [u for _, u, _ in v] for cpu, v in segs.items()}
    state_t = [ts for ts, _, _ in state]

    def ran(a: float, b: float, only: int | None = None) -> list[tuple[int, float, float, int]]:
        """(cpu, from, to, tid) of what ran in [a, b] (on CPU ``only``, None: every CPU), clipped
        to it (idle left out)."""
        out = []
        for cpu, v in segs.items():
            if only is not None and cpu != only:
                continue
            i = bisect.bisect_right(ends[cpu], a)
            while i < len(v) and v[i][0] < b:
                s0, u0, tid = v[i]
                if tid != 0:
                    out.append((cpu, max(s0, a), min(u0, b), tid))
                i += 1
        return out

    def cycle_states(a: float, b: float) -> list[tuple[float, float, str, int]]:
        """(from, to, state, cpu) of the cycle thread in [a, b]."""
        i = max(0, bisect.bisect_right(state_t, a) - 1)
        out = []
        for k in range(i, len(state)):
            ts, st, cpu = state[k]
            if ts >= b:
                break
            end = state_t[k + 1] if k + 1 < len(state) else b
            lo, hi = max(ts, a), min(end, b)
            if hi > lo:
                out.append((lo, hi, st, cpu))
        return out

    def name(tid: int) -> str:
        return trace.names.get(tid) or f"other:{comm.get(tid, tid)}"

    def cpu_of_cycle(a: float, b: float) -> float:
        return sum(u - s for s, u, st, _ in cycle_states(a, b) if st == "running")

    # every wait for a CPU of the whole trace: how long, and what held the CPU meanwhile
    waits, held_long, held_long_s = [], collections.Counter(), collections.Counter()
    for k, (ts, st, cpu) in enumerate(state):
        if st != "runnable" or k + 1 == len(state) or state[k + 1][1] != "running":
            continue
        end = state[k + 1][0]
        waits.append(end - ts)
        if end - ts > wait_s:
            by = collections.Counter()
            for _, x, y, tid in ran(ts, end, cpu):
                by[tid] += y - x
            holder = name(by.most_common(1)[0][0]) if by else "nothing (the CPU idle: the VM's)"
            held_long[holder] += 1
            held_long_s[holder] += end - ts

    per_period = [cpu_of_cycle(a, b) for a, b in zip(syncs, syncs[1:])]
    median_cpu = statistics.median(per_period) if per_period else float("nan")
    split = collections.Counter()
    others: collections.Counter = collections.Counter()   # "process:thread" -> s on a CPU in the late spans
    blockers: collections.Counter = collections.Counter()   # own-process threads running while the cycle slept
    long = []
    for k, (a, b) in enumerate(zip(syncs, syncs[1:])):
        if b - a <= factor * nominal_s:
            continue
        lo = a + nominal_s   # the missed deadline
        here = collections.Counter()
        for s, u, st, cpu in cycle_states(lo, b):
            if st == "asleep":
                mine = [(c, x, y, tid) for c, x, y, tid in ran(s, u) if trace.pids.get(tid) == own and tid != cyc]
                busy = sum(y - x for _, x, y, _ in mine)
                if busy > 0:
                    here["asleep, own process ran"] += min(busy, u - s)
                if busy < u - s:
                    here["asleep, own process idle"] += (u - s) - busy
                for _, x, y, tid in mine:
                    blockers[trace.names.get(tid, f"tid {tid}")] += y - x
            else:
                here[st] += u - s
            if st == "runnable":
                for _, x, y, tid in ran(s, u, cpu):
                    others[name(tid)] += y - x
        split.update(here)
        long.append({"at_mono_s": a, "period_ms": 1e3 * (b - a), "cycle_cpu_ms": 1e3 * per_period[k],
                     **{key: 1e3 * v for key, v in here.items()}})
    late = sum(split.values())
    w = sorted(waits)
    return {
        "traced_s": t1 - t0, "syncs": len(syncs), "long_periods": len(long),
        "cycle_thread": trace.names.get(cyc), "median_cycle_cpu_ms": 1e3 * median_cpu,
        "late_ms": 1e3 * late, "split_ms": {k: 1e3 * v for k, v in split.most_common()},
        "cpu_held_by_ms": {k: 1e3 * v for k, v in others.most_common(8)},
        "gil_held_by_ms": {k: 1e3 * v for k, v in blockers.most_common(8)},
        "periods": long,
        "waits": {"n": len(w), "p50_us": 1e6 * w[len(w) // 2] if w else math.nan,
                  "p99_us": 1e6 * w[min(len(w) - 1, int(0.99 * len(w)))] if w else math.nan,
                  "max_us": 1e6 * w[-1] if w else math.nan, "over_us": 1e6 * wait_s,
                  "over": sum(held_long.values()),
                  "held_by": {k: {"n": n, "ms": 1e3 * held_long_s[k]} for k, n in held_long.most_common(8)}},
    }


def report(r: dict) -> str:
    """The analysis in a few lines."""
    if "error" in r:
        return f"  scheduler trace: {r['error']}"
    lines = [f"  scheduler trace: {r['traced_s']:.1f} s, {r['syncs']} SYNCs, {r['long_periods']} periods over "
             f"150 %; the cycle thread's CPU a period: median {r['median_cycle_cpu_ms']:.3f} ms"]
    if not r["long_periods"]:
        return lines[0] + "\n" + report_waits(r)
    heavy = sum(1 for p in r["periods"] if p["cycle_cpu_ms"] > 1.5 * r["median_cycle_cpu_ms"])
    lines.append(f"    past the missed deadlines, {r['late_ms']:.1f} ms in all: " + ", ".join(
        f"{k} {v:.1f} ms ({100 * v / r['late_ms']:.0f} %)" for k, v in r["split_ms"].items()))
    lines.append(f"    long periods in which the cycle thread itself ran over 1.5 x its median CPU: {heavy}")
    if r["cpu_held_by_ms"]:
        lines.append("    CPU held while the cycle was runnable by: " + ", ".join(
            f"{k} {v:.2f} ms" for k, v in r["cpu_held_by_ms"].items()))
    if r["gil_held_by_ms"]:
        lines.append("    ran while the cycle slept (its own process: the GIL): " + ", ".join(
            f"{k} {v:.2f} ms" for k, v in r["gil_held_by_ms"].items()))
    return "\n".join(lines + [report_waits(r)])


def report_waits(r: dict) -> str:
    """The cycle thread's waits for a CPU over the whole trace, in two lines."""
    w = r.get("waits")
    if not w or not w["n"]:
        return "  waits for a CPU: none traced"
    line = (f"  the cycle thread's waits for a CPU (wake-up or preemption to run), {w['n']} in the trace: "
            f"p50 {w['p50_us']:.0f} us, p99 {w['p99_us']:.0f} us, max {w['max_us']:.0f} us; over "
            f"{w['over_us']:.0f} us: {w['over']}")
    if w["held_by"]:
        line += "\n    the CPU it waited for held by: " + ", ".join(
            f"{k} {v['n']} x ({v['ms']:.2f} ms)" for k, v in w["held_by"].items())
    return line
