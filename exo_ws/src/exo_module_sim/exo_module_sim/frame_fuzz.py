"""Fuzzed CAN frames for the tests (Hypothesis strategies; test equipment, imported by tests only):
random standard and extended ids with 0-8 bytes, the suite's own COB-IDs (NMT, SYNC, EMCY, the
PDOs, SDO both ways, heartbeat) with random payloads, remote (RTR) and error frames."""
from __future__ import annotations

import can
from hypothesis import strategies as st

NODES = (1, 2, 3, 4, 100)   # the modules' and the host's
SUITE_IDS = [0x000, 0x080] + [base + n for base in (0x080, 0x180, 0x200, 0x280, 0x300, 0x580, 0x600, 0x700)
                               for n in NODES]

payload = st.binary(min_size=0, max_size=8)
#: a batch: (kind, id, data) with kind std | suite | ext | rtr | err
frames = st.lists(st.one_of(
    st.tuples(st.just("std"), st.integers(0, 0x7FF), payload),
    st.tuples(st.just("suite"), st.sampled_from(SUITE_IDS), payload),
    st.tuples(st.just("ext"), st.one_of(st.integers(0, 0x1FFFFFFF), st.sampled_from(SUITE_IDS)), payload),
    st.tuples(st.just("rtr"), st.sampled_from(SUITE_IDS), st.just(b"")),
    st.tuples(st.just("err"), st.integers(0, 0x1FFFFFFF), st.binary(min_size=8, max_size=8)),
), min_size=1, max_size=30)


def message(kind: str, ident: int, data: bytes) -> can.Message:
    """The python-can message of one (kind, id, data) of ``frames``."""
    if kind == "err":
        return can.Message(arbitration_id=ident, is_extended_id=True, is_error_frame=True, data=data)
    if kind == "rtr":
        return can.Message(arbitration_id=ident, is_extended_id=False, is_remote_frame=True, dlc=8)
    return can.Message(arbitration_id=ident, is_extended_id=kind == "ext", data=data)


def foreign(batch) -> int:
    """How many frames of ``batch`` a CANopen stack must not take (extended and RTR)."""
    return sum(1 for kind, _, _ in batch if kind in ("ext", "rtr"))
