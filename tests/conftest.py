"""Shared by the cross-package tests: the fault record of each fault-injection test (written to
.venv/test-results/faults.jsonl with the test's outcome; tests/fault_table.py makes docs/faults.md
of it), the tests' helper modules on the import path, the soak's --soak-minutes flag, and the
Fast DDS shared-memory files of killed processes removed at the session's start and end
(tests/fastdds_shm.py)."""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))   # tests/rig.py (importlib import mode)
import fastdds_shm  # noqa: E402
FAULT_LOG = Path(os.environ.get("EXO_FAULT_LOG", ROOT / ".venv" / "test-results" / "faults.jsonl"))
# the records of the last long soaks (run by hand: 60 min natively, 10 min in the UML guest, with
# --soak-minutes): kept in the repository, rows of docs/faults.md
LONG_SOAK_LOG = ROOT / "docs" / "long-soak.jsonl"
LONG_SOAK_MIN = 60.0
GUEST_SOAK_MIN = 10.0


def pytest_addoption(parser):
    parser.addoption("--soak-minutes", type=float, default=None,
                     help="duration of tests/test_soak.py (default 2; the long soak: 60) and of "
                     "tests/hil/test_soak_hil.py (run only when given; the guest's long soak: 10)")


def _clean_shm(config, when: str) -> None:
    removed = fastdds_shm.clean()
    if removed["segments"] or removed["ports"]:
        # the terminal reporter starts a line of its own (the progress line may be open)
        config.pluginmanager.get_plugin("terminalreporter").write_line(f"[{when}] {fastdds_shm.summary(removed)}")


def pytest_sessionstart(session):
    _clean_shm(session.config, "session start")


def pytest_sessionfinish(session, exitstatus):
    _clean_shm(session.config, "session end")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    rep = (yield).get_result()
    if rep.when == "call":
        item.rep_call = rep


@pytest.fixture
def fault_record(request):
    """``record(category, fault, injected, reaction, **measured)``: one row of the fault table."""
    rows = []

    def record(category: str, fault: str, injected: str, reaction: str, **measured):
        rows.append({"category": category, "fault": fault, "injected": injected, "reaction": reaction,
                     "measured": measured})
    yield record
    rep = getattr(request.node, "rep_call", None)
    outcome = "passed" if rep is not None and rep.passed else "FAILED"
    lines = [json.dumps({**r, "outcome": outcome, "test": request.node.nodeid, "date": time.strftime("%Y-%m-%d"),
                         "where": "vcan0 (SocketCAN)" if "hil" in request.node.keywords
                         else "python-can virtual bus"}) + "\n" for r in rows]
    FAULT_LOG.parent.mkdir(parents=True, exist_ok=True)
    with open(FAULT_LOG, "a") as fh:
        fh.writelines(lines)
    long = {"test_soak": LONG_SOAK_MIN, "test_guest_soak": GUEST_SOAK_MIN}.get(request.node.name)
    if long is not None and (request.config.getoption("--soak-minutes") or 0) >= long:
        # one record per long soak and length (native 30 and 60 min, guest 10 min): a rerun replaces its own
        same = {(request.node.nodeid, r["injected"]) for r in rows}
        kept = [ln for ln in (LONG_SOAK_LOG.read_text().splitlines(keepends=True) if LONG_SOAK_LOG.exists() else [])
                if (json.loads(ln)["test"], json.loads(ln)["injected"]) not in same]
        mine = [json.dumps({**json.loads(ln), "commit": _commit()}) + "\n" for ln in lines]
        LONG_SOAK_LOG.write_text("".join(kept + mine))


def _commit() -> str:
    """The commit a long soak ran (its record outlives the run); "+" when the tree had changes."""
    git = ["git", "-C", str(ROOT)]
    head = subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run([*git, "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True)
    return (head or "unknown") + ("+" if dirty.stdout.strip() else "")
