"""exo-plot's one pass over a bag, without ROS: a bag written with exo_bringup.bag's BagWriter from
known signals, then the CSV tables checked row by row against those signals, the figures' thinning
of a long topic (bounded samples, a stall kept in the inter-arrival), and the /diagnostics level
changes that the modules figure draws."""
import csv

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from exo_bringup import bag_plot
from exo_bringup.bag import BagWriter
from exo_common import contract

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
T0_NS = 1_700_000_000_000_000_000
PERIOD_NS = 2_000_000                       # 500 Hz
STALL_AT, STALL_NS = 1234, 300_000_000      # one 0.3 s gap in the motor states
MOTORS = [contract.motor_name(j) for j in contract.JOINTS]


def header(t_ns):
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9),
                                    frame_id="")


def joint_state(names, t_ns, q, w, tau):
    return T["sensor_msgs/msg/JointState"](header=header(t_ns), name=list(names), position=np.array(q, float),
                                           velocity=np.array(w, float), effort=np.array(tau, float))


def diag(t_ns, level, message):
    kv = T["diagnostic_msgs/msg/KeyValue"]
    st = T["diagnostic_msgs/msg/DiagnosticStatus"](level=level, name=contract.driver_status(MOTORS[0]),
                                                   message=message, hardware_id="",
                                                   values=[kv(key="temperature_c", value=f"{30 + t_ns % 7}"),
                                                           kv(key="other", value="x")])
    return T["diagnostic_msgs/msg/DiagnosticArray"](header=header(t_ns), status=[st])


def signal(i):
    """The motor states' known values at message i: position, velocity, effort per module."""
    k = np.arange(len(MOTORS))
    return np.sin(0.01 * i + k), np.cos(0.01 * i + k), 10.0 * k + 0.001 * i


def write_bag(path, n):
    """``n`` motor and joint states at 500 Hz (one stall), a diagnostics status each 0.5 s that goes
    OK -> ERROR -> OK; returns the log times (ns) of the motor states."""
    ms, js, dg = (contract.resolve(t) for t in (contract.MOTOR_STATES, contract.JOINT_STATES, contract.DIAGNOSTICS))
    w = BagWriter(path)
    for topic, kind in ((ms, "sensor_msgs/msg/JointState"), (js, "sensor_msgs/msg/JointState"),
                        (dg, "diagnostic_msgs/msg/DiagnosticArray")):
        w.add_topic(topic, kind)
    times, t = [], T0_NS
    for i in range(n):
        t += PERIOD_NS + (STALL_NS if i == STALL_AT else 0)
        q, v, tau = signal(i)
        times.append(t)
        for topic, names in ((ms, MOTORS), (js, contract.JOINTS)):
            msg = joint_state(names, t, q, v, tau)
            w.write(topic, t, bytes(TS.serialize_cdr(msg, "sensor_msgs/msg/JointState")))
        if i % 250 == 0:
            level = 2 if n // 3 <= i < 2 * n // 3 else 0
            msg = diag(t, level, "module fault: overcurrent" if level else "ok")
            w.write(dg, t, bytes(TS.serialize_cdr(msg, "diagnostic_msgs/msg/DiagnosticArray")))
    w.close()
    return times


def test_csv_keeps_every_message_and_figures_are_thinned(tmp_path, monkeypatch):
    monkeypatch.setattr(bag_plot, "MAX_POINTS", 500)
    n = 3000
    times = write_bag(tmp_path / "bag", n)
    s, tables = bag_plot.scan(tmp_path / "bag", tmp_path / "csv")
    assert s.counts[contract.resolve(contract.MOTOR_STATES)] == n
    with open(tmp_path / "csv" / "exo__motor_states.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == n
    for i in (0, STALL_AT, STALL_AT + 1, n - 1):
        q, v, tau = signal(i)
        assert float(rows[i]["t_s"]) == pytest.approx(times[i] * 1e-9, abs=1e-6)
        for k, m in enumerate(MOTORS):
            assert float(rows[i][f"{m}/position"]) == q[k]
            assert float(rows[i][f"{m}/velocity"]) == v[k]
            assert float(rows[i][f"{m}/effort"]) == tau[k]
    track = s.tracks[s.ms]
    assert track.step == 6 and len(track.t) == 500          # ceil(3000 / 500), every 6th message drawn
    t, names, w = track.series("velocity")
    assert names == MOTORS and w.shape == (500, len(MOTORS))
    assert w[3, 2] == signal(18)[1][2]                     # sample 3 is message 18
    # the stall stays visible in the thinned inter-arrival: the largest gap of its six messages
    gaps = np.frombuffer(track.gap)
    assert gaps.max() == pytest.approx((PERIOD_NS + STALL_NS) * 1e-9, abs=1e-6)
    assert np.sort(gaps)[-2] == pytest.approx(PERIOD_NS * 1e-9, abs=1e-6)
    made = bag_plot.figures(s, tmp_path / "fig")
    # no reference in this bag: no angle and torque figures
    assert [p.name for p in made] == ["module_speeds.png", "loop_timing.png", "modules.png"]
    assert all(p.stat().st_size > 10_000 for p in made)


def test_diagnostics_kept_as_level_changes(tmp_path):
    n = 1500
    times = write_bag(tmp_path / "bag", n)
    s, _ = bag_plot.scan(tmp_path / "bag", None)
    name = contract.driver_status(MOTORS[0])
    changes = s.diag.changes[name]
    assert [c[1] for c in changes] == [0, 2, 0]
    assert changes[1][2] == "module fault: overcurrent"
    assert changes[1][0] == pytest.approx(times[500] * 1e-9)    # the first report at ERROR (n // 3)
    t, v = s.diag.series(name, "temperature_c")
    assert len(t) == len(range(0, n, 250)) and np.all((v >= 30) & (v <= 36))
    assert s.diag.series(name, "other")[0].size == 0            # only the keys a figure draws are kept
