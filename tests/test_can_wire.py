"""tests/can_wire.py on synthetic candump logs whose answers are known by construction."""
import math

import can
import pytest

import can_wire as cw

NODES = {"exo": [1, 2, 3, 4]}
P = 0.002          # s, the SYNC period of the synthetic logs
T0 = 1700000000.0  # s since the epoch, as in the driver's logs


def line(t, can_id, data=b"", ch="exo", d="T"):
    return f"({t:.6f}) {ch} {can_id:03X}#{data.hex().upper()} {d}\n"


def cycle(t, ch="exo", nodes=(1, 2, 3, 4), tpdo_at=0.0002, step=0.0001, rpdo_at=0.0010):
    """One cycle as the issue wants it: SYNC at t, TPDO1 of each node at t + tpdo_at + i*step,
    RPDO1 of each at t + rpdo_at + i*step."""
    out = [line(t, 0x080, ch=ch)]
    out += [line(t + tpdo_at + i * step, 0x180 + n, bytes(8), ch, "R") for i, n in enumerate(nodes)]
    out += [line(t + rpdo_at + i * step, 0x200 + n, bytes(8), ch) for i, n in enumerate(nodes)]
    return out


def write(tmp_path, lines, name="can.log"):
    p = tmp_path / name
    p.write_text("".join(lines))
    return cw.read_log(p)


def test_parse_matches_python_can_writer(tmp_path):
    """What python-can's own candump writer writes reads back as the frames given to it."""
    msgs = [can.Message(timestamp=T0 + 0.5, arbitration_id=0x080, data=b"", is_extended_id=False, channel="exo"),
            can.Message(timestamp=T0 + 0.5002, arbitration_id=0x181, data=bytes(range(8)), is_extended_id=False,
                        channel="exo", is_rx=True),
            can.Message(timestamp=T0 + 0.5003, arbitration_id=0x701, is_remote_frame=True, is_extended_id=False,
                        channel="exo", is_rx=False),
            can.Message(timestamp=T0 + 0.5004, arbitration_id=0x12345, data=b"\x01", is_extended_id=True,
                        channel="can1")]
    log = tmp_path / "w.log"
    with can.Logger(str(log)) as w:
        for m in msgs:
            w.on_message_received(m)
    frames = cw.read_log(log)
    assert [(f.channel, f.can_id, f.data, f.remote, f.extended) for f in frames] == \
        [("exo", 0x080, b"", False, False), ("exo", 0x181, bytes(range(8)), False, False),
         ("exo", 0x701, b"", True, False), ("can1", 0x12345, b"\x01", False, True)]
    assert [f.rx for f in frames][1:3] == [True, False]
    assert [f.t for f in frames] == pytest.approx([m.timestamp for m in msgs], abs=1e-6)


def test_bad_line_names_its_number(tmp_path):
    p = tmp_path / "bad.log"
    p.write_text(line(T0, 0x080) + "(12.5) exo 18Z#00\n")
    with pytest.raises(ValueError, match="line 2"):
        cw.read_log(p)


def test_classify():
    assert cw.classify(0x080) == ("SYNC", 0)
    assert cw.classify(0x083) == ("EMCY", 3)
    assert cw.classify(0x184) == ("TPDO1", 4)
    assert cw.classify(0x202) == ("RPDO1", 2)
    assert cw.classify(0x281) == ("TPDO2", 1)
    assert cw.classify(0x764) == ("HEARTBEAT", 100)
    assert cw.classify(0x000) == ("NMT", 0)
    assert cw.classify(0x180) == ("OTHER", 0)


def test_ideal_cycles(tmp_path):
    """100 cycles exactly as wanted: every figure follows from the construction."""
    frames = write(tmp_path, [x for k in range(100) for x in cycle(T0 + k * P)])
    sync = cw.sync_periods(frames, P)["exo"]
    assert sync["n"] == 99 and sync["p50_ms"] == pytest.approx(2.0, abs=1e-3)
    assert sync["under_80"] == sync["over_150"] == sync["over_300"] == 0
    order = cw.cycle_order(frames, NODES)["exo"]
    assert order["cycles"] == 99 and order["in_order"] == 99 and order["fraction"] == 1.0
    lat = cw.tpdo_to_rpdo(frames, NODES)["exo"]
    # last TPDO1 at +0.5 ms, first RPDO1 at +1.0 ms
    assert lat["n"] == 99 and lat["p99_ms"] == pytest.approx(0.5, abs=2e-3) and lat["after_next_sync"] == 0
    lag = cw.tpdo1_lag(frames, NODES)["exo"]
    assert lag["last"]["p50_ms"] == pytest.approx(0.5, abs=2e-3)
    assert lag["all"]["n"] == 99 * 4 and lag["all"]["max_ms"] == pytest.approx(0.5, abs=2e-3)
    assert cw.operational_span(frames, NODES) == (pytest.approx(T0), pytest.approx(T0 + 98 * P))


def test_burst_after_a_stall(tmp_path):
    """SYNC at 0..9 P, a stall to 16 P (a 7 P period), then four catch-up SYNCs 0.1 ms apart,
    then on the grid again from 18 P: periods are 9 x P, 7 P, 4 x 0.05 P, 18 P - (16 P + 0.4 ms) = 1.8 P,
    then P. Under 80 %: 4; over 150 %: 2 (7 P, 1.8 P); over 300 %: 1."""
    ts = [k * P for k in range(10)] + [16 * P + j * 0.0001 for j in range(5)] + [k * P for k in range(18, 30)]
    frames = write(tmp_path, [line(T0 + t, 0x080) for t in ts])
    s = cw.sync_periods(frames, P)["exo"]
    assert s["n"] == len(ts) - 1
    assert (s["under_80"], s["over_150"], s["over_300"]) == (4, 2, 1)
    assert s["max_ms"] == pytest.approx(14.0, abs=1e-3)
    assert s["min_ms"] == pytest.approx(0.1, abs=1e-3)
    assert s["over_150_frac"] == pytest.approx(2 / s["n"])
    long = cw.long_sync_periods(frames, P)["exo"]   # where: the stall's SYNC and the one after the burst
    assert [(round((t - T0) / P, 3), round(g / P, 3)) for t, g in long] == [(9.0, 7.0), (16.2, 1.8)]
    assert cw.long_sync_periods(frames, P, factor=3.0)["exo"] == long[:1]


def test_period_stats_of_plain_times():
    s = cw.period_stats([0.0, 0.002, 0.004, 0.010], 0.002)   # periods 2, 2, 6 ms
    assert (s["n"], s["over_150"], s["over_300"], s["under_80"]) == (3, 1, 0, 0)
    assert s["p50_ms"] == pytest.approx(2.0) and s["max_ms"] == pytest.approx(6.0)
    assert math.isnan(cw.period_stats([1.0], 0.002)["p99_ms"])


def test_out_of_order_and_missing(tmp_path):
    """20 cycles; in cycle 5 the RPDO1 of node 1 goes out before the TPDO1 of node 4; in cycle 9
    node 3's TPDO1 is missing; in cycle 12 node 2's RPDO1 is sent twice. 19 cycles have a next
    SYNC, 3 of them are broken, one way each."""
    lines = []
    for k in range(20):
        c = cycle(T0 + k * P)
        if k == 5:
            c = cycle(T0 + k * P, rpdo_at=0.00045)      # RPDO1 node 1 at +0.45 ms, TPDO1 node 4 at +0.5 ms
        if k == 9:
            c = [x for x in c if " 183#" not in x]
        if k == 12:
            c.append(line(T0 + k * P + 0.0015, 0x202, bytes(8)))
        lines += sorted(c, key=lambda s: float(s[1:s.index(")")]))
    frames = write(tmp_path, lines)
    o = cw.cycle_order(frames, NODES)["exo"]
    assert o["cycles"] == 19 and o["in_order"] == 16
    assert (o["rpdo_before_tpdo"], o["missing_tpdo1"], o["duplicate"], o["missing_rpdo1"]) == (1, 1, 1, 0)
    lat = cw.tpdo_to_rpdo(frames, NODES)["exo"]
    # cycle 9 has no full feedback; in cycle 5 the first RPDO1 after the last TPDO1 (node 4's, +0.5 ms)
    # is node 2's (+0.55 ms): 0.05 ms; in the other 17, 0.5 ms
    assert lat["n"] == 18
    assert lat["max_ms"] == pytest.approx(0.5, abs=2e-3) and lat["p50_ms"] == pytest.approx(0.5, abs=2e-3)
    assert lat["p99_ms"] == pytest.approx(0.5, abs=2e-3)
    assert cw._stats_ms([0.00005])["max_ms"] == pytest.approx(0.05)


def test_commands_one_cycle_late(tmp_path):
    """The driver sending each cycle's RPDO1s right after its SYNC (commands from the previous
    feedback): every cycle fails the order, and the feedback -> command latency is the period less
    the last TPDO1's lag plus the first RPDO1's offset (2 - 0.5 + 0.05 = 1.55 ms), after the next SYNC."""
    lines = []
    for k in range(50):
        t = T0 + k * P
        lines += [line(t, 0x080)] + [line(t + 0.00005 * (i + 1), 0x200 + n, bytes(8)) for i, n in enumerate((1, 2, 3, 4))]
        lines += [line(t + 0.0002 + 0.0001 * i, 0x180 + n, bytes(8), d="R") for i, n in enumerate((1, 2, 3, 4))]
    frames = write(tmp_path, lines)
    assert cw.cycle_order(frames, NODES)["exo"]["in_order"] == 0
    lat = cw.tpdo_to_rpdo(frames, NODES)["exo"]
    assert lat["n"] == 49 and lat["p50_ms"] == pytest.approx(1.55, abs=2e-3)
    assert lat["max_ms"] == pytest.approx(1.55, abs=2e-3)
    assert lat["after_next_sync"] == 49 and lat["no_rpdo"] == 0


def test_two_buses_and_node_mapping(tmp_path):
    """Two channels named as the demo names them (not the parameter file's): the nodes each
    carries decide its bus; the cycle is judged per channel."""
    lines = []
    for k in range(30):
        lines += cycle(T0 + k * 0.001, ch="exo0", nodes=(1, 2), step=0.00005, rpdo_at=0.0004)
        lines += cycle(T0 + k * 0.001 + 0.00001, ch="exo1", nodes=(3, 4), step=0.00005, rpdo_at=0.0004)
    frames = write(tmp_path, sorted(lines, key=lambda s: float(s[1:s.index(")")])))
    cfg = {"channels": ["can0", "can1"], "buses": [[1, 2], [3, 4]], "bitrate": 1000000, "sync_period_s": 0.001}
    nodes = cw.channel_nodes(frames, cfg)
    assert nodes == {"exo0": [1, 2], "exo1": [3, 4]}
    o = cw.cycle_order(frames, nodes)
    assert o["exo0"]["fraction"] == 1.0 and o["exo1"]["fraction"] == 1.0
    assert cw.sync_periods(frames, 0.001)["exo1"]["p50_ms"] == pytest.approx(1.0, abs=1e-3)
    named = [f._replace(channel={"exo0": "can0", "exo1": "can1"}[f.channel]) for f in frames]
    assert cw.channel_nodes(named, cfg) == {"can0": [1, 2], "can1": [3, 4]}
    # the run overrode the layout (the demo's --buses 2 against a one-bus parameter file): each
    # channel's nodes are those whose TPDO1s it carries
    one_bus = {**cfg, "channels": ["vcan0"], "buses": [[1, 2, 3, 4]]}
    assert cw.channel_nodes(frames, one_bus) == {"exo0": [1, 2], "exo1": [3, 4]}


def test_monotonic(tmp_path):
    lines = [line(T0 + k * P, 0x080) for k in range(10)]
    lines.insert(5, line(T0 + 3 * P - 0.0007, 0x181, bytes(8), d="R"))   # line 6, after line 5's SYNC at 4 P
    lines.insert(8, line(T0 + 6 * P, 0x182, bytes(8), d="R"))            # line 9: the same stamp as line 8
    m = cw.monotonic(write(tmp_path, lines))
    assert m["lines"] == 12 and m["backward"] == 1 and m["first_backward_line"] == 6
    assert m["max_backward_ms"] == pytest.approx(P * 1e3 + 0.7, abs=1e-3)   # from 4 P to 3 P - 0.7 ms
    assert m["equal"] == 1


def test_crc15_check_value():
    """The catalogued check value of CRC-15/CAN: 0x059E for the ASCII bytes 123456789."""
    bits = [(b >> k) & 1 for b in b"123456789" for k in range(7, -1, -1)]
    assert cw.crc15(bits) == 0x059E


def test_stuff_bits_count_the_stuff_bit():
    assert cw.stuff_bits([1] * 4) == 0
    assert cw.stuff_bits([1] * 5) == 1
    assert cw.stuff_bits([1] * 5 + [0] * 4) == 2    # the stuffed 0 and four more 0s make five
    assert cw.stuff_bits([0] * 34) == 6


def test_frame_bits_bounds_and_known_frame():
    """id 0, no data: 19 dominant bits then a zero CRC (of zeros) = 34 zeros, 6 stuff bits,
    13 fixed bits: 53. Every frame lies between no stuffing (47 + 8 n) and the worst case
    (+ floor((34 + 8 n - 1) / 4))."""
    assert cw.frame_bits(0x000, b"") == 53
    import random
    rng = random.Random(1)
    for _ in range(300):
        n = rng.randint(0, 8)
        data = bytes(rng.choice([0, 255, rng.randrange(256)]) for _ in range(n))
        b = cw.frame_bits(rng.randrange(0x800), data)
        assert 47 + 8 * n <= b <= 47 + 8 * n + (34 + 8 * n - 1) // 4


def test_bus_load(tmp_path):
    """100 frames of 53 bits in each 0.1 s window (windows at multiples of 0.1 s of the clock;
    frames 0.99 ms apart, 1.7 ms clear of the windows' ends) at 1 Mbit/s: 5.3 % in each of the
    windows but the first and the last (left out: 8)."""
    lines = [line(T0 + 0.0003 + w * 0.1 + j * 0.00099, 0x000) for w in range(10) for j in range(100)]
    load = cw.bus_load(write(tmp_path, lines), 1_000_000, 0.1)["exo"]
    assert load["windows"] == 8 and load["bits"] == 53 * 1000
    assert load["mean"] == pytest.approx(0.053) and load["max"] == pytest.approx(0.053)


def test_analyse_uses_the_parameter_file(tmp_path):
    """The repository's parameter file: 4 nodes on one bus, 500 Hz. The span starts at the first
    cycle where every module answered (boot cycles have SYNC only)."""
    lines = [line(T0 + k * P, 0x080) for k in range(5)]
    lines += [x for k in range(5, 60) for x in cycle(T0 + k * P)]
    (tmp_path / "can.log").write_text("".join(lines))
    a = cw.analyse(tmp_path / "can.log")
    assert a["nodes"] == {"exo": [1, 2, 3, 4]} and a["nominal_ms"] == pytest.approx(2.0)
    assert a["span"] == [pytest.approx(T0 + 5 * P), pytest.approx(T0 + 58 * P)]
    assert a["order"]["exo"]["cycles"] == 53 and a["order"]["exo"]["fraction"] == 1.0
    assert a["kinds"]["exo"]["SYNC"] == 54
