"""exo-plot: figures and CSV tables of a walk from its bag (any bag the recorder wrote, a recovered one too).

    exo-plot BAG [--out DIR] [--namespace NS]   (DIR defaults to BAG/../plots; NS: the graph's, exo)

The bag is read once, message by message, with rosbags' AnyReader (metadata.yaml and every split
file): the CSV rows are written as they are read, and a line of a figure holds at most MAX_POINTS
samples (a longer topic thinned to every k-th message, said in the title; the inter-arrival keeps
the largest gap of each k), so an hour-long bag is plotted in bounded memory. Time axes: seconds
from the bag's first message, on the log time (the recorder's receive time). Figures (PNG):
  walk_angles.png    reference (/exo/reference) vs measured (/exo/joint_states) joint angles, deg
  walk_torques.png   feed-forward (reference effort) and measured joint torque (/exo/joint_states) -- the
                     paper's Figs. 11-12 from a run -- and the module torques (/exo/motor_states), N m
  module_speeds.png  module output speeds (/exo/motor_states velocity), rad/s -- the paper's Fig. 14
  loop_timing.png    inter-arrival of /exo/reference and /exo/motor_states; the controller's period
                     and the driver's measurement -> command delay from /diagnostics, ms
  modules.png        module temperatures (deg C) and the level of every /diagnostics status on a time
                     line (OK / WARN / ERROR / STALE), with the fault messages
CSV: DIR/csv/<topic>.csv, one row per message (t_s = log time since the epoch, stamp_s = header).
A figure whose topics are not in the bag is left out and said so. The topics are the graph's
(exo_common.contract) in its namespace, /exo unless told otherwise (a graph started with another).
"""
from __future__ import annotations

import argparse
import csv
import sys
from array import array
from pathlib import Path

import matplotlib
import numpy as np
from rosbags.highlevel import AnyReader

from exo_common import contract, diagnostics
from exo_common.stamps import stamp_s

from .bag import closed_bag_problem

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

LEVELS = diagnostics.NAMES
LEVEL_COLORS = {0: "tab:green", 1: "gold", 2: "tab:red", 3: "0.6"}


# a line of a figure holds at most this many samples: a longer topic is thinned to every k-th
# message (said in the figure's title). A 1,200-pixel-wide figure shows no more, and matplotlib
# takes ~1 KB a drawn point (200,000 points on a log axis: 227 MB), so an hour at 500 Hz (1.8 M
# messages a topic) is drawn in bounded memory; the CSV tables keep every message
MAX_POINTS = 20_000


class _Track:
    """One topic's samples for the figures, read message by message: the log time and per-joint
    ``fields`` (a flat array('d'), 8 bytes a value) of every ``step``-th message, and the
    inter-arrival of every message as the largest gap since the sample before (thinning never hides
    a stall)."""

    def __init__(self, step: int, fields: tuple[str, ...]):
        self.step, self.fields = step, fields
        self.names: list[str] = []
        self.t, self.gap_t, self.gap = array("d"), array("d"), array("d")
        self.v = {f: array("d") for f in fields}
        self.n = 0
        self._last = self._worst = None

    def arrive(self, t: float) -> bool:
        """Count a message at log time ``t``; True when it is one to sample."""
        if self._last is not None:
            self._worst = max(self._worst or 0.0, t - self._last)
        self._last = t
        keep = self.n % self.step == 0
        self.n += 1
        if keep and self._worst is not None:
            self.gap_t.append(t)
            self.gap.append(self._worst)
            self._worst = None
        return keep

    def sample(self, t: float, names, values: dict) -> None:
        """``values``: field -> the message's sequence (by joint, in ``names`` order)."""
        if not self.names:
            self.names = list(names)
        self.t.append(t)
        for f in self.fields:
            seq = values[f]
            self.v[f].extend(_at(seq, i) for i in range(len(self.names)))

    def finish(self) -> None:
        if self._worst is not None:
            self.gap_t.append(self._last)
            self.gap.append(self._worst)
            self._worst = None

    def series(self, field: str):
        """(t, names, values[n, joints]) of the samples' ``field``."""
        return (np.frombuffer(self.t), self.names,
                np.frombuffer(self.v[field]).reshape(-1, max(1, len(self.names))))

    def thinned(self) -> str:
        return f" (1 message in {self.step} drawn, of {self.n})" if self.step > 1 else ""


class _Diagnostics:
    """What the figures use of /diagnostics, read message by message: each status name's level
    changes (t, level, message) and last report time, and the values of ``KEYS`` over time."""

    KEYS = ("temperature_c", "period_p99_ms", "period_max_ms", "command_age_p99_ms")

    def __init__(self):
        self.changes: dict[str, list[tuple[float, int, str]]] = {}
        self.last: dict[str, float] = {}
        self.values: dict[tuple[str, str], tuple[array, array]] = {}

    def add(self, t: float, msg) -> None:
        for s in msg.status:
            ch = self.changes.setdefault(s.name, [])
            level = int(s.level)
            if not ch or ch[-1][1] != level:
                ch.append((t, level, s.message))
            self.last[s.name] = t
            for kv in s.values:
                if kv.key in self.KEYS:
                    tv = self.values.setdefault((s.name, kv.key), (array("d"), array("d")))
                    tv[0].append(t)
                    tv[1].append(_number(kv.value))

    def series(self, name: str, key: str):
        """(t, value) of one key of one status over the bag (empty arrays if never reported)."""
        t, v = self.values.get((name, key), (array("d"), array("d")))
        return np.frombuffer(t), np.frombuffer(v)


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:   # "", "never", ...
        return np.nan


# -- CSV ---------------------------------------------------------------------------------------
def _header(m) -> list[str] | None:
    """The CSV header of a topic from its first message ``m``; None for a type not tabulated."""
    kind = type(m).__name__
    if kind == "sensor_msgs__msg__JointState":
        return ["t_s", "stamp_s"] + [f"{n}/{f}" for n in m.name for f in ("position", "velocity", "effort")]
    if kind == "trajectory_msgs__msg__JointTrajectory":
        return ["t_s", "stamp_s"] + [f"{n}/{f}" for n in m.joint_names
                                     for f in ("position", "velocity", "acceleration", "effort")]
    if kind == "std_msgs__msg__Float64MultiArray":
        labels = m.layout.dim[0].label.split(",") if len(m.layout.dim) else []
        return ["t_s"] + (labels if len(labels) == len(m.data) else [f"data_{i}" for i in range(len(m.data))])
    if kind == "diagnostic_msgs__msg__DiagnosticArray":
        return ["t_s", "stamp_s", "name", "level", "message", "values"]
    return None


def _rows(t: float, m) -> list[list]:
    """The CSV rows of one message (log time ``t``) of a tabulated type (a DiagnosticArray: one a status)."""
    kind = type(m).__name__
    if kind == "sensor_msgs__msg__JointState":
        return [[t, stamp_s(m.header)] + [v for i in range(len(m.name)) for v in (
            _at(m.position, i), _at(m.velocity, i), _at(m.effort, i))]]
    if kind == "trajectory_msgs__msg__JointTrajectory":
        p = m.points[0] if len(m.points) else None
        return [[t, stamp_s(m.header)] + [v for i in range(len(m.joint_names)) for v in (
            (_at(p.positions, i), _at(p.velocities, i), _at(p.accelerations, i), _at(p.effort, i))
            if p is not None else (np.nan,) * 4)]]
    if kind == "std_msgs__msg__Float64MultiArray":
        return [[t] + list(m.data)]
    return [[t, stamp_s(m.header), s.name, LEVELS.get(int(s.level), s.level), s.message,
             ";".join(f"{kv.key}={kv.value}" for kv in s.values)] for s in m.status]


def _at(seq, i):
    return float(seq[i]) if i < len(seq) else np.nan


class _CsvTables:
    """DIR/<topic>.csv, one writer a topic, written as the bag is read."""

    def __init__(self, out: Path):
        self.out, self.files, self.writers, self.untabulated = out, {}, {}, set()

    def add(self, topic: str, t: float, m) -> None:
        w = self.writers.get(topic)
        if w is None:
            if topic in self.untabulated:
                return
            head = _header(m)
            if head is None:
                print(f"exo-plot: {topic}: {type(m).__name__} is not tabulated; no CSV", file=sys.stderr)
                self.untabulated.add(topic)
                return
            self.out.mkdir(parents=True, exist_ok=True)
            path = self.out / (topic.strip("/").replace("/", "__") + ".csv")
            self.files[topic] = fh = open(path, "w", newline="")
            self.writers[topic] = w = csv.writer(fh)
            w.writerow(head)
        w.writerows(_rows(t, m))

    def close(self) -> list[Path]:
        for fh in self.files.values():
            fh.close()
        return [Path(fh.name) for fh in self.files.values()]


# -- one pass over the bag -----------------------------------------------------------------------
class Scan:
    """What one pass over a bag gives the figures: the tracks of the reference, the joint states and
    the motor states (the graph's topics in ``namespace``), the /diagnostics digest, each topic's
    message count and the bag's first log time (s since the epoch)."""

    def __init__(self, counts: dict[str, int], namespace: str):
        self.ref, self.js, self.ms = (contract.resolve(t, namespace) for t in (
            contract.REFERENCE, contract.JOINT_STATES, contract.MOTOR_STATES))
        step = lambda topic: max(1, -(-counts.get(topic, 0) // MAX_POINTS))   # noqa: E731 (ceil)
        self.tracks = {self.ref: _Track(step(self.ref), ("positions", "effort")),
                       self.js: _Track(step(self.js), ("position", "effort")),
                       self.ms: _Track(step(self.ms), ("effort", "velocity"))}
        self.diag = _Diagnostics()
        self.counts: dict[str, int] = {}
        self.t0 = None

    def add(self, topic: str, t: float, m) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + 1
        if self.t0 is None:
            self.t0 = t
        track = self.tracks.get(topic)
        if track is not None and track.arrive(t):
            if topic == self.ref:
                if len(m.points):
                    p = m.points[0]
                    track.sample(t, m.joint_names, {"positions": p.positions, "effort": p.effort})
            else:
                track.sample(t, m.name, {f: getattr(m, f) for f in track.fields})
        elif topic == contract.DIAGNOSTICS:
            self.diag.add(t, m)

    def has(self, *topics) -> bool:
        return all(self.tracks[t].t if t in self.tracks else self.counts.get(t) for t in topics)


def scan(bag: Path, csv_dir: Path | None, namespace: str = contract.NAMESPACE) -> tuple[Scan, list[Path]]:
    """Read ``bag`` once (rosbags' AnyReader, every split, in log-time order): the Scan for the
    figures, and with ``csv_dir`` the CSV tables written there (their paths)."""
    tables = _CsvTables(csv_dir) if csv_dir is not None else None
    try:
        with AnyReader([Path(bag)]) as reader:
            counts: dict[str, int] = {}
            for conn in reader.connections:
                counts[conn.topic] = counts.get(conn.topic, 0) + conn.msgcount
            s = Scan(counts, namespace)
            for conn, t_ns, raw in reader.messages():
                m = reader.deserialize(raw, conn.msgtype)
                t = t_ns * 1e-9
                s.add(conn.topic, t, m)
                if tables is not None:
                    tables.add(conn.topic, t, m)
    finally:
        written = tables.close() if tables is not None else []
    for track in s.tracks.values():
        track.finish()
    return s, written


# -- figures -----------------------------------------------------------------------------------
def _per_joint(names, draw, unit: str, title: str, path: Path) -> Path:
    """One panel per joint, ``draw(ax, joint_index)`` in each; saved as ``path``."""
    fig, axes = plt.subplots(len(names), 1, figsize=(10, 2.2 * len(names)), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for i, (ax, j) in enumerate(zip(axes, names)):
        draw(ax, i)
        ax.set_ylabel(f"{j} ({unit})")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def figures(s: Scan, out: Path, span: tuple[float, float] | None = None) -> list[Path]:
    """The figures the bag's topics allow; ``span`` (epoch s) is shaded grey (the evaluated walk)."""
    out.mkdir(parents=True, exist_ok=True)
    t0, made = s.t0, []
    ref, js, ms = (s.tracks[t] for t in (s.ref, s.js, s.ms))

    def shade(ax):
        if span:
            ax.axvspan(span[0] - t0, span[1] - t0, color="0.93", zorder=0)

    if s.has(s.ref, s.js):
        tr, names, qr = ref.series("positions")
        ffr = ref.series("effort")[2]
        tj, _, q = js.series("position")
        tau = js.series("effort")[2]

        def angles(ax, i):
            ax.plot(tr - t0, np.rad2deg(qr[:, i]), "k--", lw=1, label="reference")
            ax.plot(tj - t0, np.rad2deg(q[:, i]), "C0", lw=1, label="measured")
            shade(ax)

        def torques(ax, i):
            ax.plot(tr - t0, ffr[:, i], "k--", lw=1, label="feed-forward (model)")
            ax.plot(tj - t0, tau[:, i], "C1", lw=1, label="joint torque (measured)")
            shade(ax)
        made.append(_per_joint(names, angles, "deg", "Joint angles: reference vs measured" + js.thinned(),
                               out / "walk_angles.png"))
        if s.has(s.ms):
            tm, mnames, taum = ms.series("effort")
            mi = {n: k for k, n in enumerate(mnames)}

            def torques_and_modules(ax, i):
                torques(ax, i)
                k = mi.get(contract.motor_name(names[i]))
                if k is not None:
                    ax.plot(tm - t0, taum[:, k], "C2", lw=0.8, label="module torque (measured)")
            made.append(_per_joint(names, torques_and_modules, "N m", "Torques (paper Figs. 11-12 from a run)"
                                   + js.thinned(), out / "walk_torques.png"))
    else:
        print(f"exo-plot: no {s.ref} or {s.js}: no angle and torque figures", file=sys.stderr)
    if s.has(s.ms):
        tm, mnames, w = ms.series("velocity")

        def speeds(ax, i):
            ax.plot(tm - t0, w[:, i], "C3", lw=0.8, label="module output speed (measured)")
            shade(ax)
        made.append(_per_joint(mnames, speeds, "rad/s", "Module speeds (paper Fig. 14 from a run)" + ms.thinned(),
                               out / "module_speeds.png"))
    made.append(_timing(s, out / "loop_timing.png"))
    if s.diag.changes:
        made.append(_modules(s, out / "modules.png"))
    return made


def _legend_or_note(ax, note: str):
    """The axes' legend, or ``note`` in their middle when nothing was drawn (a short or partial bag)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, note, ha="center", va="center", transform=ax.transAxes)


def _timing(s: Scan, path) -> Path:
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for topic, color in ((s.ref, "C0"), (s.ms, "C1")):
        track = s.tracks[topic]
        if track.gap:
            worst = " (largest of each sample's messages)" if track.step > 1 else ""
            a1.plot(np.frombuffer(track.gap_t) - s.t0, np.frombuffer(track.gap) * 1e3, color, lw=0.6,
                    label=f"{topic} inter-arrival{worst}")
    a1.set_ylabel("ms")
    a1.set_yscale("log")
    _legend_or_note(a1, "fewer than two messages of the reference and the motor states")
    a1.set_title("Loop timing")
    for name, key, label in ((contract.CONTROLLER_STATUS, "period_p99_ms", "controller period p99"),
                             (contract.CONTROLLER_STATUS, "period_max_ms", "controller period max")):
        t, v = s.diag.series(name, key)
        if t.size:
            a2.plot(t - s.t0, v, lw=1, label=label)
    for name in sorted(n for n in s.diag.changes if contract.is_driver_bus_status(n)):
        t, v = s.diag.series(name, "command_age_p99_ms")
        if t.size:
            a2.plot(t - s.t0, v, lw=1, label=f"measurement -> command p99 (bus {contract.bus_of_status(name)})")
    a2.set_ylabel("ms (last diagnostics window)")
    a2.set_xlabel("time (s)")
    _legend_or_note(a2, "no controller or driver timing in this bag's /diagnostics")
    for a in (a1, a2):
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _modules(s: Scan, path) -> Path:
    d, t0 = s.diag, s.t0
    names = sorted(d.changes)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 3 + 0.35 * len(names)), sharex=True,
                                 gridspec_kw={"height_ratios": [1, max(1.0, 0.12 * len(names))]})
    for name in names:
        t, v = d.series(name, "temperature_c")
        if t.size:
            a1.plot(t - t0, v, lw=1, label=name.split(": ")[-1])
    a1.set_ylabel("temperature (deg C)")
    a1.set_title("Modules: temperature; /diagnostics levels (faults named)")
    if a1.lines:
        a1.legend(fontsize=8)
    faults = []
    for row, name in enumerate(names):
        changes = d.changes[name]
        # each level from its first report to the next change (the last: to the last report + 0.5 s)
        ends = [c[0] for c in changes[1:]] + [d.last[name] + 0.5]
        for (t, level, msg), t_end in zip(changes, ends):
            a2.barh(row, t_end - t, left=t - t0, color=LEVEL_COLORS.get(level, "k"), height=0.8)
            if level == 2:
                faults.append((t, name, msg))
    for t, name, msg in faults[:12]:
        a2.annotate(msg[:40], (t - t0, names.index(name)), fontsize=7, color="darkred")
    a2.set_yticks(range(len(names)), [f"driver: {contract.driver_status_subject(n)}" if contract.is_driver_status(n)
                                      else n for n in names], fontsize=8)
    a2.set_xlabel("time (s)")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in LEVEL_COLORS.values()]
    a2.legend(handles, LEVELS.values(), fontsize=7, loc="upper right", ncol=4)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_bag(bag: Path, out: Path, span: tuple[float, float] | None = None,
             namespace: str = contract.NAMESPACE) -> dict:
    """Figures in ``out`` and CSV tables in ``out``/csv from one pass over ``bag``."""
    s, tables = scan(bag, out / "csv", namespace)
    if not s.counts:
        raise ValueError(f"{bag}: the bag holds no messages")
    return {"figures": figures(s, out, span), "csv": tables, "messages": dict(s.counts)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="exo-plot", description="figures and CSV of a walk from its bag")
    ap.add_argument("bag", type=Path)
    ap.add_argument("--out", type=Path, default=None, help="default: BAG/../plots")
    ap.add_argument("--namespace", default=contract.NAMESPACE,
                    help=f"the recorded graph's ROS namespace (default {contract.NAMESPACE})")
    args = ap.parse_args(argv)
    out = args.out or args.bag.resolve().parent / "plots"
    problem = closed_bag_problem(args.bag)
    if problem:
        print(f"exo-plot: {problem}", file=sys.stderr)
        return 1
    try:
        r = plot_bag(args.bag, out, namespace=args.namespace)
    except ValueError as exc:
        print(f"exo-plot: {exc}", file=sys.stderr)
        return 1
    print(f"exo-plot: {sum(r['messages'].values())} messages of {len(r['messages'])} topics; wrote "
          f"{', '.join(p.name for p in r['figures'])} and {len(r['csv'])} CSV files in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
