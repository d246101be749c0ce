"""exo_common.object_host: objects in a child process, used through proxies (what the control
process's cycle process relies on)."""
import os
import threading
import time
from pathlib import Path

import pytest

from exo_common.object_host import CYCLE_STALE_S, Host, HostGone, RemoteError
from exo_common.polling import poll_until


@pytest.fixture
def host(monkeypatch):
    # the host process imports this directory's test equipment (serving_loop.py)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, (str(Path(__file__).parent),
                                                                    os.environ.get("PYTHONPATH")))))
    h = Host("test")
    yield h
    h.close()


def serving(host):
    """A ServingLoop in the host, once it answers (the I/O thread hands over at its next look)."""
    loop = host.new("serving_loop:ServingLoop")
    assert poll_until(lambda: loop.value == 0 and loop.served()["cycle"] > 0, 5.0)
    return loop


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


def test_a_serving_thread_answers_attribute_reads_and_writes_and_hands_calls_to_a_worker(host):
    """What the bus cycle relies on: the reference chunk (an attribute write) and diagnostics'
    reads are answered by the cycle thread between its cycles, no other thread of the host woken;
    a call or a property (code of the object) goes to a worker, never to the cycle thread."""
    loop = serving(host)
    before = loop.served()
    for k in range(20):
        loop.value = k
        assert loop.value == k
    after = loop.served()
    assert after["cycle"] - before["cycle"] == 40 and after["io"] == before["io"], (before, after)
    assert after["worker"] == before["worker"] + 1   # the served() call itself
    assert loop.thread_name == "object-host"         # a property: the connection's worker


def test_a_slow_call_holds_up_neither_the_serving_thread_nor_other_requests(host):
    loop = serving(host)
    ev = host.new("threading:Event")
    waited = []
    t = threading.Thread(target=lambda: waited.append(ev.wait(1.5)))
    t.start()
    time.sleep(0.2)
    n0, t0 = loop.loops, time.monotonic()
    loop.value = 7                      # answered while the other connection's call waits
    assert loop.value == 7 and time.monotonic() - t0 < 0.5
    time.sleep(0.5)
    assert loop.loops - n0 > 30         # 5 ms cycles: ~100 in the 0.5 s
    ev.set()
    t.join(5)
    assert waited == [True]


def test_a_serving_thread_that_stops_serving_or_ends_leaves_the_requests_to_the_io_thread(host):
    loop = serving(host)
    loop.pause = True                   # a cycle that hangs: it serves no more and releases nothing
    time.sleep(0.05)                    # (once the serving window it was set in has closed)
    t0 = time.monotonic()
    io0 = loop.served()["io"]           # answered once the loop is CYCLE_STALE_S quiet
    assert time.monotonic() - t0 < CYCLE_STALE_S + 2.0
    loop.value = 3
    assert loop.value == 3 and loop.served()["io"] >= io0 + 2
    loop.pause = False
    assert poll_until(lambda: loop.served()["cycle"] > 0 and loop.value == 3, 5.0)
    loop.stop()                         # it ends: release(), the I/O thread reads again at once
    io1 = loop.served()["io"]
    t0 = time.monotonic()
    loop.value = 4
    assert loop.value == 4 and loop.served()["io"] == io1 + 2 and time.monotonic() - t0 < 0.5


def test_a_request_still_arriving_holds_up_no_serving_thread(host):
    """multiprocessing sends a message over 16 kB (a reference chunk) as its header and then its
    body; a serving thread that began to read it would wait for the body (for as long as the
    sender's thread waits for its GIL). It is left to the worker: the cycle goes on meanwhile."""
    import pickle
    import struct
    loop = serving(host)
    conn = host._connection()   # this thread's connection: the request written by hand, in two parts
    big = pickle.dumps(("set", loop._oid, "blob", b"x" * 40_000))
    conn._send(struct.pack("!i", len(big)))
    counts = []   # the loop's cycles, read on another thread's connection (this one awaits its answer)
    reader = threading.Thread(target=lambda: counts.extend([loop.loops, time.sleep(0.4), loop.loops]))
    reader.start()
    reader.join(5)
    assert counts[2] - counts[0] > 30, counts   # 5 ms cycles: ~80 in the 0.4 s
    conn._send(big)
    assert pickle.loads(conn.recv_bytes()) == (True, None)
    assert loop.blob == b"x" * 40_000
