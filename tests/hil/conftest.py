import itertools
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # the tests' helper module (importlib import mode)
from graph import GUEST_SYSCALL_US, RATE_HZ, UML, Graph, vcan_available  # noqa: E402

_domains = itertools.count(int(os.environ.get("EXO_HIL_DOMAIN_BASE", "40")))


HERE = Path(__file__).parent


def pytest_report_header(config):
    where = (f"UML guest, a system call {GUEST_SYSCALL_US:.0f} us" if UML else "native vcan")
    return f"HIL: {where}; driver + emulator pair at {RATE_HZ:g} Hz"


def pytest_collection_modifyitems(config, items):
    for item in items:  # the hook sees the whole session: mark only the tests of this directory
        if HERE in Path(item.fspath).parents:
            item.add_marker(pytest.mark.hil)
    # the guest's soak runs only when asked for, with its duration (deselected, not skipped)
    if config.getoption("--soak-minutes") is None:
        soak = [i for i in items if i.name == "test_guest_soak"]
        if soak:
            config.hook.pytest_deselected(items=soak)
            items[:] = [i for i in items if i not in soak]


@pytest.fixture
def graph_factory(tmp_path, request):
    """Start emulator + driver processes over vcan0 in a fresh ROS domain. Fails (never skips)
    where there is no vcan0: run these through scripts/test-hil, which provides one."""
    if not vcan_available():
        pytest.fail("no vcan0 here: HIL tests need SocketCAN; run ./scripts/test-hil (it boots a UML "
                    "guest with vcan0 where the kernel has none)")
    graphs = []

    def make(**kw):
        g = Graph(next(_domains), log_dir=tmp_path, **kw)
        graphs.append(g)
        return g

    yield make
    for g in graphs:
        g.close()
    if request.node.rep_call.failed if hasattr(request.node, "rep_call") else False:
        for f in sorted(tmp_path.glob("*.log")):
            print(f"---- {f.name} (last 3000 chars)\n{f.read_text()[-3000:]}")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    rep = (yield).get_result()
    setattr(item, f"rep_{rep.when}", rep)
