"""The CANopen cycle as it was on the wire, from a candump ``-l`` log alone (rclpy-free, and
independent of exo_can_driver: its own parser, COB-ID map and CAN bit counts).

A log line is ``(TIMESTAMP) CHANNEL ID#DATA [R|T]`` (TIMESTAMP in s; ID 3 hex digits standard, 8
extended; ``ID#R`` a remote frame; python-can's writer adds R = received, T = sent). File order
is the order a writer handled the frames, not necessarily time order (the driver logs received
frames from another thread than its sends; python-can's writer only raises a stamp below the
file's first one to it): the analyses sort by time (stably), ``monotonic`` counts the steps back.

CANopen predefined connection set, ``node`` = 1..127: SYNC 0x080, EMCY 0x080+node, TPDO1
0x180+node, RPDO1 0x200+node, TPDO2 0x280+node, heartbeat 0x700+node, NMT 0x000, SDO 0x580+node
(server -> client) and 0x600+node.

A *cycle* of a channel is the interval from one SYNC to the next one on that channel. Every function
takes the frames (``read_log``) and, where it needs to know the modules, ``nodes`` = channel ->
node ids of that bus (``channel_nodes``). Times in s in the frames; in the returned dicts periods,
latencies and lags are in ms (keys ``*_ms``), loads are fractions of the bit rate, fractions are
0..1. ``span`` = (t0, t1) in s keeps frames with t0 <= t <= t1 (None: all).
"""
from __future__ import annotations

import bisect
import math
from collections import Counter, namedtuple
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DRIVER_CONFIG = ROOT / "exo_ws/src/exo_can_driver/exo_can_driver/config/can_driver.yaml"

SYNC = 0x080
CAN_ERR_FLAG = 0x20000000   # Linux can.h: the id of an error frame carries it
# function code (COB-ID & 0x780) -> kind; 0x080 with node 0 is SYNC, with a node EMCY
FUNCTIONS = {0x000: "NMT", 0x080: "EMCY", 0x180: "TPDO1", 0x200: "RPDO1", 0x280: "TPDO2",
             0x300: "RPDO2", 0x380: "TPDO3", 0x400: "RPDO3", 0x480: "TPDO4", 0x500: "RPDO4",
             0x580: "SDO_TX", 0x600: "SDO_RX", 0x700: "HEARTBEAT"}

# t: s; data: bytes; remote: RTR; extended: 29-bit id; error: error frame; rx: True received,
# False sent, None not said; line: 1-based line number in the file
Frame = namedtuple("Frame", "t channel can_id data remote extended error rx line")


# ---------------------------------------------------------------------------------------------
# reading

def parse_line(text: str, line: int = 0) -> Frame | None:
    """One candump -l line -> Frame; blank lines and ``#`` comments -> None; anything else that is
    not of the format raises ValueError naming the line."""
    s = text.strip()
    if not s or s.startswith("#"):
        return None
    try:
        stamp, channel, frame, *rest = s.split()
        if not (stamp.startswith("(") and stamp.endswith(")")) or len(rest) > 1 or "##" in frame:
            raise ValueError
        t = float(stamp[1:-1])
        ident, payload = frame.split("#", 1)
        can_id = int(ident, 16)
        extended = len(ident) == 8
        if len(ident) not in (3, 8) or not math.isfinite(t):
            raise ValueError
        error = extended and bool(can_id & CAN_ERR_FLAG)
        remote = payload.upper().startswith("R")
        data = b"" if remote else bytes.fromhex(payload)
        if len(data) > 8:
            raise ValueError
        rx = {"R": True, "T": False}[rest[0]] if rest else None
    except (ValueError, KeyError):
        raise ValueError(f"line {line}: not a candump -l frame: {s[:80]!r}") from None
    return Frame(t, channel, can_id & 0x1FFFFFFF, data, remote, extended, error, rx, line)


def read_log(path, keep=None) -> list[Frame]:
    """Every frame of a candump -l file, in file order; ``keep(frame) -> bool`` (None: all) holds
    only those a long log's analysis needs in memory."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no CAN log at {path}")
    with open(path) as f:
        return [fr for i, text in enumerate(f, 1)
                if (fr := parse_line(text, i)) is not None and (keep is None or keep(fr))]


def classify(can_id: int) -> tuple[str, int]:
    """Standard COB-ID -> (kind, node): ("SYNC", 0), ("TPDO1", 3), ... ("OTHER", 0)."""
    if can_id == SYNC:
        return "SYNC", 0
    func, node = can_id & 0x780, can_id & 0x07F
    kind = FUNCTIONS.get(func)
    if kind is None or (node == 0 and kind != "NMT") or (kind == "NMT" and can_id != 0):
        return "OTHER", 0
    return kind, node


def _within(frames, span):
    if span is None:
        return list(frames)
    t0, t1 = span
    return [f for f in frames if t0 <= f.t <= t1]


def _by_channel(frames, span=None) -> dict[str, list[Frame]]:
    """channel -> its standard data frames in time order (stable: file order among equal stamps)."""
    out: dict[str, list[Frame]] = {}
    for f in sorted(_within(frames, span), key=lambda f: f.t):
        if not f.error and not f.extended:
            out.setdefault(f.channel, []).append(f)
    return out


# ---------------------------------------------------------------------------------------------
# which nodes are on which channel

def load_config(path=DRIVER_CONFIG) -> dict:
    """The driver's parameter file -> {"channels": [...], "buses": [[node ids of bus 0], ...],
    "bitrate": bit/s, "sync_period_s": s}."""
    import yaml
    p = yaml.safe_load(Path(path).read_text())["/**"]["ros__parameters"]
    ids, bus = p["modules"]["node_ids"], p["modules"]["bus"]
    if len(ids) != len(bus):
        raise ValueError(f"{path}: modules.node_ids and modules.bus differ in length")
    buses = [[n for n, b in zip(ids, bus) if b == k] for k in range(max(bus) + 1)]
    return {"channels": list(p["channels"]), "buses": buses, "bitrate": int(p["bitrate"]),
            "sync_period_s": float(p["sync_period_s"])}


def channel_nodes(frames, config: dict) -> dict[str, list[int]]:
    """channel of the log -> node ids of the modules on it. Where the log names the parameter
    file's channels, by their index; otherwise (the demo overrides the channel names) each channel
    gets the parameter file's bus whose nodes it carries most TPDO1/heartbeat frames of -- and
    where that cannot tell the channels apart (the run overrode the bus layout too, e.g. the demo's
    --buses 2 against a one-bus file), the nodes whose TPDO1s (the modules' own answers) are on it."""
    chans = sorted({f.channel for f in frames if not f.error})
    if chans and set(chans) <= set(config["channels"][:len(config["buses"])]):
        return {c: list(config["buses"][config["channels"].index(c)]) for c in chans}
    seen: dict[str, Counter] = {c: Counter() for c in chans}
    for f in frames:
        if not f.error and not f.extended:
            kind, node = classify(f.can_id)
            if kind in ("TPDO1", "HEARTBEAT"):
                seen[f.channel][node] += 1
    out = {}
    for c in chans:
        score = [sum(seen[c][n] for n in bus) for bus in config["buses"]]
        if max(score, default=0) == 0:
            continue   # no module answered on it (a channel of the host's frames only)
        out[c] = list(config["buses"][int(np.argmax(score))])
    if len({tuple(v) for v in out.values()}) != len(out):
        tpdo1 = {c: sorted({classify(f.can_id)[1] for f in frames if f.channel == c and not f.error
                            and not f.extended and classify(f.can_id)[0] == "TPDO1"}) for c in out}
        if len({tuple(v) for v in tpdo1.values()}) != len(tpdo1) or not all(tpdo1.values()):
            raise ValueError(f"channels {sorted(out)} cannot be told apart: parameter file {out}, TPDO1 {tpdo1}")
        return tpdo1
    return out


# ---------------------------------------------------------------------------------------------
# SYNC periodicity

def _pct(x, q) -> float:
    return float(np.percentile(x, q)) if len(x) else math.nan


def period_stats(times_s, nominal_s: float) -> dict:
    """Periods between successive ``times_s`` (s, ascending) against ``nominal_s``: count, p50, p99,
    min, max (ms) and how many are under 80 %, over 150 % and over 300 % of nominal (counts and
    fractions of the periods). Also used for the empty-loop baseline (benchmarks/empty_loop.py)."""
    t = np.asarray(times_s, dtype=float)
    p = np.diff(t) if t.size > 1 else np.zeros(0)
    n = int(p.size)
    out = {"n": n, "nominal_ms": nominal_s * 1e3, "span_s": float(t[-1] - t[0]) if n else 0.0,
           "p50_ms": _pct(p, 50) * 1e3, "p99_ms": _pct(p, 99) * 1e3,
           "min_ms": float(p.min()) * 1e3 if n else math.nan, "max_ms": float(p.max()) * 1e3 if n else math.nan}
    for key, sel in (("under_80", p < 0.8 * nominal_s), ("over_150", p > 1.5 * nominal_s),
                     ("over_300", p > 3.0 * nominal_s)):
        out[key] = int(sel.sum())
        out[key + "_frac"] = out[key] / n if n else math.nan
    return out


def sync_periods(frames, nominal_s: float, span=None) -> dict[str, dict]:
    """channel -> period_stats of its SYNC frames (times in time order)."""
    return {c: period_stats([f.t for f in fs if f.can_id == SYNC], nominal_s)
            for c, fs in _by_channel(frames, span).items() if any(f.can_id == SYNC for f in fs)}


def long_sync_periods(frames, nominal_s: float, factor: float = 1.5, span=None) -> dict[str, list[tuple[float, float]]]:
    """channel -> (epoch s of the SYNC that began it, period s) of every SYNC period over
    ``factor`` x ``nominal_s``: where on the wire the cycle was late."""
    out = {}
    for c, fs in _by_channel(frames, span).items():
        t = [f.t for f in fs if f.can_id == SYNC]
        out[c] = [(a, b - a) for a, b in zip(t, t[1:]) if b - a > factor * nominal_s]
    return out


# ---------------------------------------------------------------------------------------------
# the cycle: SYNC, TPDO1 of every module, RPDO1 of every module, next SYNC

def _cycles(fs: list[Frame], nodes: list[int]):
    """Per cycle of one channel's time-ordered frames: (index of its SYNC, of the next SYNC,
    {node: [indices of its TPDO1]}, {node: [indices of its RPDO1]}). The last SYNC opens no cycle."""
    syncs = [i for i, f in enumerate(fs) if f.can_id == SYNC]
    want = set(nodes)
    for a, b in zip(syncs, syncs[1:]):
        tp: dict[int, list[int]] = {}
        rp: dict[int, list[int]] = {}
        for i in range(a + 1, b):
            kind, node = classify(fs[i].can_id)
            if node in want and kind == "TPDO1":
                tp.setdefault(node, []).append(i)
            elif node in want and kind == "RPDO1":
                rp.setdefault(node, []).append(i)
        yield a, b, tp, rp


def cycle_order(frames, nodes: dict[str, list[int]], span=None) -> dict[str, dict]:
    """channel -> {cycles, in_order, fraction, missing_tpdo1, missing_rpdo1, duplicate,
    rpdo_before_tpdo}. A cycle is in order when each module of the channel sent exactly one TPDO1
    and got exactly one RPDO1 in it and every TPDO1 precedes every RPDO1; the other counts say how
    many cycles broke each of these conditions (a cycle can break several)."""
    out = {}
    for c, fs in _by_channel(frames, span).items():
        if c not in nodes:
            continue
        r = Counter()
        for _, _, tp, rp in _cycles(fs, nodes[c]):
            r["cycles"] += 1
            miss_t = any(n not in tp for n in nodes[c])
            miss_r = any(n not in rp for n in nodes[c])
            dup = any(len(v) > 1 for v in tp.values()) or any(len(v) > 1 for v in rp.values())
            late = bool(tp) and bool(rp) and max(max(v) for v in tp.values()) > min(min(v) for v in rp.values())
            r["missing_tpdo1"] += miss_t
            r["missing_rpdo1"] += miss_r
            r["duplicate"] += dup
            r["rpdo_before_tpdo"] += late
            r["in_order"] += not (miss_t or miss_r or dup or late)
        out[c] = {k: int(r[k]) for k in ("cycles", "in_order", "missing_tpdo1", "missing_rpdo1",
                                         "duplicate", "rpdo_before_tpdo")}
        out[c]["fraction"] = r["in_order"] / r["cycles"] if r["cycles"] else math.nan
    return out


def _stats_ms(x) -> dict:
    x = np.asarray(x, dtype=float) * 1e3
    return {"n": int(x.size), "p50_ms": _pct(x, 50), "p99_ms": _pct(x, 99),
            "max_ms": float(x.max()) if x.size else math.nan}


def tpdo_to_rpdo(frames, nodes: dict[str, list[int]], span=None) -> dict[str, dict]:
    """channel -> latency from the last TPDO1 of a cycle (the modules' feedback complete) to the
    first RPDO1 after it on the channel (the first command that can have used it): n, p50, p99,
    max (ms), over the cycles in which every module's TPDO1 came; ``after_next_sync``: how many of
    those first RPDO1s came only after the next SYNC; ``no_rpdo``: cycles with no RPDO1 after."""
    out = {}
    for c, fs in _by_channel(frames, span).items():
        if c not in nodes:
            continue
        rpdo_idx = [i for i, f in enumerate(fs) if classify(f.can_id)[0] == "RPDO1"
                    and classify(f.can_id)[1] in nodes[c]]
        lat, after, none = [], 0, 0
        for _, b, tp, _ in _cycles(fs, nodes[c]):
            if any(n not in tp for n in nodes[c]):
                continue
            last = max(max(v) for v in tp.values())
            k = bisect.bisect_right(rpdo_idx, last)   # np.searchsorted would copy the list each cycle
            if k == len(rpdo_idx):
                none += 1
                continue
            lat.append(fs[rpdo_idx[k]].t - fs[last].t)
            after += rpdo_idx[k] > b
        out[c] = {**_stats_ms(lat), "after_next_sync": after, "no_rpdo": none}
    return out


def tpdo1_lag(frames, nodes: dict[str, list[int]], span=None) -> dict[str, dict]:
    """channel -> how long after its cycle's SYNC each TPDO1 came (``all``: every TPDO1 in a cycle)
    and the last one of each cycle in which every module answered (``last``): n, p50, p99, max ms."""
    out = {}
    for c, fs in _by_channel(frames, span).items():
        if c not in nodes:
            continue
        every, last = [], []
        for a, _, tp, _ in _cycles(fs, nodes[c]):
            lags = [fs[i].t - fs[a].t for v in tp.values() for i in v]
            every += lags
            if lags and all(n in tp for n in nodes[c]):
                last.append(max(lags))
        out[c] = {"all": _stats_ms(every), "last": _stats_ms(last)}
    return out


def operational_span(frames, nodes: dict[str, list[int]]) -> tuple[float, float] | None:
    """(t0, t1) s: from the first to the last SYNC whose cycle has every module's TPDO1, on every
    channel at once (the latest first, the earliest last); None if a channel never had one."""
    t0, t1 = -math.inf, math.inf
    for c, fs in _by_channel(frames).items():
        if c not in nodes:
            continue
        full = [fs[a].t for a, _, tp, _ in _cycles(fs, nodes[c]) if all(n in tp for n in nodes[c])]
        if not full:
            return None
        t0, t1 = max(t0, full[0]), min(t1, full[-1])
    return (t0, t1) if t0 < t1 else None


# ---------------------------------------------------------------------------------------------
# bus load: bits of each frame as the controller puts them on the wire

def crc15(bits) -> int:
    """CAN's CRC-15 (polynomial 0x4599, register starting at 0) of a bit sequence."""
    crc = 0
    for b in bits:
        feedback = b ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if feedback:
            crc ^= 0x4599
    return crc


def stuff_bits(bits) -> int:
    """Stuff bits a transmitter inserts in ``bits``: one of the opposite value after every five
    equal bits, the stuff bit itself counting towards the next run."""
    n, run, last = 0, 0, None
    for b in bits:
        run = run + 1 if b == last else 1
        last = b
        if run == 5:
            n += 1
            last, run = 1 - b, 1
    return n


def _bits(value: int, width: int) -> list[int]:
    return [(value >> k) & 1 for k in range(width - 1, -1, -1)]


def frame_bits(can_id: int, data: bytes, remote: bool = False, extended: bool = False,
               dlc: int | None = None) -> int:
    """Bits of one classic CAN data/remote frame on the wire, from SOF to the end of the 3-bit
    intermission: the stuffed SOF..CRC sequence (its real stuffing) + CRC delimiter, ACK slot and
    delimiter, 7-bit EOF, 3-bit intermission. ``dlc`` of a remote frame: 0 if not given."""
    dlc = len(data) if dlc is None else dlc
    if extended:
        head = [0] + _bits(can_id >> 18, 11) + [1, 1] + _bits(can_id & 0x3FFFF, 18) + [int(remote), 0, 0]
    else:
        head = [0] + _bits(can_id, 11) + [int(remote), 0, 0]
    seq = head + _bits(dlc, 4) + [b for byte in (b"" if remote else data) for b in _bits(byte, 8)]
    seq += _bits(crc15(seq), 15)
    return len(seq) + stuff_bits(seq) + 13


def bus_load(frames, bitrate: float, window_s: float = 0.1, span=None) -> dict[str, dict]:
    """channel -> bus load per window of ``window_s`` (windows at multiples of ``window_s`` of the
    log's clock, the first and the last one left out as maybe partial) as a fraction of ``bitrate``
    from the frames' real bit counts: windows, mean, p99, max; frames and bits in all."""
    out = {}
    for c, fs in _by_channel(frames, span).items():
        t = np.array([f.t for f in fs])
        bits = np.array([frame_bits(f.can_id, f.data, f.remote) for f in fs], dtype=float)
        k = (t // window_s).astype(np.int64)   # windows on a grid of the clock: every channel alike
        per = np.bincount(k - k[0], weights=bits)[1:-1]   # the first and last may be partial
        load = per / (bitrate * window_s)
        out[c] = {"windows": int(load.size), "mean": float(load.mean()) if load.size else math.nan,
                  "p99": _pct(load, 99), "max": float(load.max()) if load.size else math.nan,
                  "frames": len(fs), "bits": int(bits.sum())}
    return out


# ---------------------------------------------------------------------------------------------

def monotonic(frames) -> dict:
    """Timestamps in file order: lines, steps back in time (count, largest in ms, first line),
    steps of zero (two frames with one stamp)."""
    t = np.array([f.t for f in frames])
    d = np.diff(t) if t.size > 1 else np.zeros(0)
    back = np.flatnonzero(d < 0)
    return {"lines": len(frames), "backward": int(back.size),
            "max_backward_ms": float(-d[back].min()) * 1e3 if back.size else 0.0,
            "first_backward_line": int(frames[back[0] + 1].line) if back.size else None,
            "equal": int((d == 0).sum())}


def analyse(path, config_path=DRIVER_CONFIG, nominal_s: float | None = None,
            window_s: float = 0.1, span="operational") -> dict:
    """Everything above for one log: ``nominal_s`` the SYNC period (default: the parameter file's),
    ``span`` (t0, t1), None (whole log) or "operational" (operational_span: while every module
    answered SYNC). Returns {"span", "nodes", "sync", "order", "tpdo_to_rpdo", "tpdo1_lag",
    "bus_load", "monotonic", "kinds"} (kinds: frames per kind and channel over the span)."""
    cfg = load_config(config_path)
    frames = read_log(path)
    if not frames:
        raise ValueError(f"{path}: no frames")
    nodes = channel_nodes(frames, cfg)
    if span == "operational":
        span = operational_span(frames, nodes)
        if span is None:
            raise ValueError(f"{path}: no cycle in which every module ({nodes}) answered SYNC")
    nominal_s = nominal_s or cfg["sync_period_s"]
    kinds = {c: dict(Counter(classify(f.can_id)[0] for f in fs)) for c, fs in _by_channel(frames, span).items()}
    return {"span": list(span) if span else None, "nominal_ms": nominal_s * 1e3, "nodes": nodes,
            "sync": sync_periods(frames, nominal_s, span), "order": cycle_order(frames, nodes, span),
            "tpdo_to_rpdo": tpdo_to_rpdo(frames, nodes, span), "tpdo1_lag": tpdo1_lag(frames, nodes, span),
            "bus_load": bus_load(frames, cfg["bitrate"], window_s, span), "monotonic": monotonic(frames),
            "kinds": kinds}


if __name__ == "__main__":
    import argparse
    import json
    ap = argparse.ArgumentParser(description="the CANopen cycle of a candump -l log")
    ap.add_argument("log")
    ap.add_argument("--rate", type=float, default=None, help="SYNC rate Hz (default: the parameter file's)")
    ap.add_argument("--config", default=str(DRIVER_CONFIG))
    a = ap.parse_args()
    print(json.dumps(analyse(a.log, a.config, 1.0 / a.rate if a.rate else None), indent=1))
