"""exo_common.object_host: objects in a child process, used through proxies (what the control
process's cycle process relies on)."""
import os
import threading
import time

import pytest

from exo_common.object_host import Host, HostGone, RemoteError
from exo_common.polling import poll_until


@pytest.fixture
def host():
    h = Host("test")
    yield h
    h.close()


def test_values_methods_and_attributes_cross_as_copies(host):
    d = host.new("collections:OrderedDict", [("a", 1)])
    with pytest.raises(TypeError):
        d["b"] = 2                  # a proxy is not the object: item access is not forwarded
    d.update(b=2)                   # a method call runs in the host
    assert d.copy() == {"a": 1, "b": 2}   # a picklable result comes back as a copy
    ns = host.new("types:SimpleNamespace", x=1.5)
    ns.x = 2.5                      # attribute writes go to the host
    assert ns.x == 2.5
    assert ns.__class__ is not None   # dunder names stay the proxy's own


def test_an_unpicklable_result_stays_in_the_host_as_a_proxy_and_a_proxy_argument_is_the_object(host):
    holder = host.new("types:SimpleNamespace", lock=None)
    lk = host.new("threading:Lock")            # a lock does not pickle
    holder.lock = lk                           # a proxy as an argument: the hosted lock itself
    again = holder.lock                        # comes back as a proxy of the same object
    assert again.acquire(False) is True        # it is the lock made above ...
    assert lk.locked() is True                 # ... seen through both proxies
    again.release()
    assert lk.locked() is False


def test_exceptions_come_back_as_themselves_or_with_their_type_and_message(host):
    d = host.new("collections:OrderedDict")
    with pytest.raises(KeyError):
        d.popitem()
    with pytest.raises(AttributeError):
        d.no_such_method()
    with pytest.raises(ModuleNotFoundError):
        host.new("no_such_module:Thing")
    locks = host.new("types:SimpleNamespace", items=[host.new("threading:Lock")])
    with pytest.raises(RemoteError, match="does not pickle"):   # a container is not kept whole
        locks.items  # noqa: B018


def test_a_slow_call_of_one_thread_holds_up_no_other_threads_calls(host):
    ev = host.new("threading:Event")
    waited = []
    t = threading.Thread(target=lambda: waited.append(ev.wait(3.0)))
    t.start()
    t0 = time.monotonic()
    ns = host.new("types:SimpleNamespace", x=1)   # this thread's connection: answered while the other waits
    assert ns.x == 1 and time.monotonic() - t0 < 2.0
    ev.set()
    t.join(5)
    assert waited == [True]


def test_a_call_interrupted_before_its_answer_leaves_the_next_call_in_step(host):
    """Ctrl-C raises KeyboardInterrupt in the main thread wherever it is, also between a request
    and its answer; the answer still comes and must not be taken as the next call's."""
    import signal
    ev = host.new("threading:Event")
    ns = host.new("types:SimpleNamespace", x=1)

    class Interrupted(Exception):
        pass

    def interrupt(*_):
        raise Interrupted()
    old = signal.signal(signal.SIGALRM, interrupt)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.2)
        with pytest.raises(Interrupted):
            ev.wait(1.0)   # answered False after 1 s, long after the interruption
    finally:
        signal.signal(signal.SIGALRM, old)
    time.sleep(1.2)
    assert ns.x == 1


def test_the_host_closes_its_objects_and_ends_with_its_owner_gone(tmp_path):
    h = Host("test")
    f = h.new("builtins:open", str(tmp_path / "x.txt"), "w")
    f.write("kept")
    h.close()   # close() of every object made: the file is flushed and closed
    assert (tmp_path / "x.txt").read_text() == "kept"
    assert not h.alive
    with pytest.raises(HostGone):
        h.new("types:SimpleNamespace")


def test_a_host_whose_owner_is_killed_ends(tmp_path):
    """The owner is a child of the test that makes a host and is SIGKILLed: the host must end
    (a killed control process leaves no bus cycle running)."""
    import signal
    import subprocess
    import sys
    pid_file = tmp_path / "pid"
    code = ("import sys, time; from exo_common.object_host import Host; h = Host('orphan'); "
            "h.new('types:SimpleNamespace'); open(sys.argv[1], 'w').write(str(h.pid)); time.sleep(60)")
    owner = subprocess.Popen([sys.executable, "-c", code, str(pid_file)])
    try:
        assert poll_until(lambda: pid_file.exists() and pid_file.read_text(), 30)
        host_pid = int(pid_file.read_text())
        os.kill(owner.pid, signal.SIGKILL)
        owner.wait()

        def gone():
            try:
                os.kill(host_pid, 0)
            except ProcessLookupError:
                return True
            # a zombie until init reaps it: its state is Z
            with open(f"/proc/{host_pid}/stat") as fh:
                return fh.read().rsplit(")", 1)[1].split()[0] == "Z"
        assert poll_until(gone, 5)
    finally:
        owner.kill()
