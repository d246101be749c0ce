"""Objects made and kept in a process of their own, used from this one through proxies (rclpy-free).

Why: the bus cycle is real-time Python code, and a Python thread waits for the GIL whenever another
thread of its process holds it. With the ROS side (executor, subscriptions, services, DDS
callbacks) in the same process the cycle's SYNC periods over 150 % were 35-125 x those of an empty
loop; the same cycle alone in a process without rclpy was within the empty loop's own noise
(docs/architecture.md, "The control cycle"). So the control process keeps its ROS nodes and hosts the cycle's
objects (driver, controller core, emulated modules, monitoring feed) in a child process that
imports no rclpy; the nodes call them through ``Proxy`` objects.

Protocol: multiprocessing.connection (pickled messages on an abstract Unix socket, authenticated
by a random key given on the child's stdin). Each calling thread of the owner has a connection of
its own. Who answers: every wake-up of another thread of the host asks for the GIL, which the bus
cycle then has to give up in the middle of a cycle, so a real-time thread of the host may serve
the requests itself in its idle time (``serving()``: ``serve_until(t)`` between its cycles,
``release()`` when it ends); otherwise, and when it has not served for ``CYCLE_STALE_S`` (a cycle
that hangs must not silence its diagnostics), the host's I/O thread does. Setting a plain
attribute (the controller's reference chunk, the walking flag) or reading one that holds a number
or a string (a counter, a state's name) is answered where it is read; a method call, a property,
a read of a container or an object (its pickling may take milliseconds), ``new`` and ``exit`` go
to the connection's worker thread, so a slow call (a CiA 402 walk, a recover) holds up neither
the cycle nor another thread's calls.
Requests: make an object (``Host.new("package.module:Factory", *args)``), read an attribute
(a callable comes back as a method of the proxy), set one, call a method. A value that pickles
(numbers, strings, dicts, dataclasses, numpy arrays) comes back as a copy; one that does not (an
object with threads, locks or files: a driver, a log) stays in the host and comes back as a proxy
of its own, the same one for the same object. A Proxy given as an argument is the hosted object
itself in the host. An exception raised in the host is raised again here (as
itself if it pickles, else as RemoteError with its type and message).

Lifetime: the host ends when its owner asks (``Host.close``: every hosted object's ``close()`` in
reverse order of making, then exit), on SIGTERM (the same), or when its owner is gone (its parent
process changed: a SIGKILLed owner leaves no cycle behind, and the modules' watchdogs take the
torque off once SYNC and the host heartbeat stop).
"""
from __future__ import annotations

import collections
import fcntl
import importlib
import os
import pickle
import queue
import secrets
import selectors
import signal
import socket
import struct
import subprocess
import sys
import termios
import threading
import time
import types
from multiprocessing.connection import Client, Listener

from . import leave_realtime, os_thread
from .polling import poll_until

OWNER_CHECK_S = 0.2       # the host looks at its parent this often
CONNECT_TIMEOUT_S = 60.0  # a fresh Python with numpy/scipy/canopen: seconds in the one-CPU UML guest
CYCLE_STALE_S = 0.5       # a serving thread that has not served this long: the I/O thread takes over
_HEAPTYPE = 1 << 9        # Py_TPFLAGS_HEAPTYPE: a class of Python code
_METHODS = (types.FunctionType, types.MethodDescriptorType, types.BuiltinFunctionType)
_SCALARS = (int, float, bool, str, type(None))
_READ = object()          # a worker's job: read the connection's request itself (it was still arriving)
_CALLABLE = "__exo_object_host_callable__"
_HOST_MAIN = "import sys; from exo_common.object_host import main; main(sys.argv[1:])"


class RemoteError(RuntimeError):
    """An exception in the host that could not come back as itself: its type and message."""


class HostGone(RuntimeError):
    """The host process ended (or never started): its objects are gone."""


class Proxy:
    """A hosted object: attribute reads, writes and method calls go to the host."""

    def __init__(self, host: "Host", oid: int):
        object.__setattr__(self, "_host", host)
        object.__setattr__(self, "_oid", oid)
        object.__setattr__(self, "_methods", {})

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        methods = self._methods
        if name in methods:
            return methods[name]
        value = self._host._request(("get", self._oid, name))
        if isinstance(value, str) and value == _CALLABLE:
            def method(*args, **kwargs):
                return self._host._request(("call", self._oid, name, args, kwargs))
            method.__name__ = name
            methods[name] = method   # a method stays one; a value is read anew each time
            return method
        return value

    def __setattr__(self, name: str, value) -> None:
        self._host._request(("set", self._oid, name, value))

    def __reduce__(self):
        return (_Ref, (self._oid,))


class _Ref:
    """A proxy as it travels to the host (replaced by the hosted object there), and a kept object
    as it comes back (replaced by a proxy of it here)."""

    def __init__(self, oid: int):
        self.oid = oid


class Host:
    """The owner's side: ``Host(name)`` starts the host process (the same Python, this process's
    environment; its output goes where this process's does)."""

    def __init__(self, name: str):
        self.name = name
        self._address = f"exo-{name}-{os.getpid()}-{secrets.token_hex(6)}"
        self._key = secrets.token_bytes(24)
        # main() of this module as imported (not as __main__: the classes it pickles are this module's)
        self.proc = subprocess.Popen([sys.executable, "-c", _HOST_MAIN, name, self._address, str(os.getpid())],
                                     stdin=subprocess.PIPE)
        self.proc.stdin.write(self._key.hex().encode() + b"\n")
        self.proc.stdin.close()
        self._local = threading.local()
        self._closed = False

    @property
    def pid(self) -> int:
        return self.proc.pid

    @property
    def alive(self) -> bool:
        return leave_realtime.exit_status(self.proc) is None   # not reaped here: by close(), at normal priority

    def check(self) -> None:
        """HostGone (with the exit status) if the host process has ended."""
        code = leave_realtime.exit_status(self.proc)
        if code is not None:
            raise HostGone(f"{self.name} process ended (exit {code})")

    def _connection(self):
        conn = getattr(self._local, "conn", None)
        if conn is None:
            box = []

            def connect():
                self.check()
                try:
                    box.append(Client("\0" + self._address, family="AF_UNIX", authkey=self._key))
                    return True
                except (FileNotFoundError, ConnectionRefusedError):
                    return False
            if not poll_until(connect, CONNECT_TIMEOUT_S, step_s=0.02):
                raise HostGone(f"{self.name} process did not answer in {CONNECT_TIMEOUT_S:g} s")
            conn = self._local.conn = box[0]
        return conn

    def _request(self, req):
        if self._closed:
            raise HostGone(f"{self.name} process closed")
        conn = self._connection()
        try:
            conn.send(req)
            ok, value = pickle.loads(conn.recv_bytes())
        except (EOFError, OSError) as exc:
            self._drop(conn)
            raise HostGone(f"{self.name} process gone ({type(exc).__name__})") from None
        except BaseException:
            # interrupted between request and answer (Ctrl-C's KeyboardInterrupt in the main thread):
            # the answer may still come, so this connection is out of step; the next call opens another
            self._drop(conn)
            raise
        if not ok:
            raise value
        return Proxy(self, value.oid) if isinstance(value, _Ref) else value

    def _drop(self, conn) -> None:
        self._local.conn = None
        try:
            conn.close()
        except OSError:
            pass

    def new(self, factory: str, *args, **kwargs) -> Proxy:
        """``factory`` ("package.module:name") called in the host with the arguments -> its proxy."""
        return self._request(("new", factory, args, kwargs))

    def close(self, timeout_s: float = 5.0) -> None:
        """Every hosted object's close() (newest first), then the host's exit; killed if it hangs."""
        if self._closed:
            return
        if self.alive:
            try:
                self._request(("exit",))
            except HostGone:
                pass
        self._closed = True
        leave_realtime.reap(self.proc, timeout_s)


# -------------------------------------------------------------------------------------- the host

class _Server:
    def __init__(self, owner: int):
        self.owner = owner
        self.objects: dict[int, object] = {}
        self.made: list[int] = []          # made by "new" (closed at the end), in order
        self._oid_of: dict[int, int] = {}  # id(object) -> its number: one proxy per object
        self.next_id = 1
        self.lock = threading.Lock()   # the table only: never held while a hosted object runs
        self.closing = threading.Event()
        # the connections: read by one thread at a time, the holder of ``reader`` (the I/O thread
        # or the serving thread); the others hand theirs over through ``added`` and the wake pipe
        # select(2): its timeout in microseconds (epoll's and poll's are whole milliseconds, rounded up:
        # a serving thread would wake up to 1 ms past its deadline); a host has a few dozen descriptors
        self.selector = selectors.SelectSelector()
        self.added: collections.deque = collections.deque()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self.selector.register(self._wake_r, selectors.EVENT_READ, None)
        self.reader = threading.Lock()
        self.workers: dict[object, queue.SimpleQueue] = {}   # connection -> its worker's jobs
        self.served = {"cycle": 0, "io": 0, "worker": 0}   # requests answered where (tests)
        self.by_cycle = False       # a serving thread answers; the I/O thread waits
        self.cycle_served_at = 0.0  # monotonic s of the serving thread's last serve_until
        self.resume = threading.Event()

    def _resolve(self, v):
        if isinstance(v, _Ref):
            return self.objects[v.oid]
        if isinstance(v, (list, tuple)):
            return type(v)(self._resolve(x) for x in v)
        if isinstance(v, dict):
            return {k: self._resolve(x) for k, x in v.items()}
        return v

    def _keep(self, obj) -> _Ref:
        with self.lock:
            oid = self._oid_of.get(id(obj))
            if oid is None:
                oid, self.next_id = self.next_id, self.next_id + 1
                self.objects[oid] = obj
                self._oid_of[id(obj)] = oid
        return _Ref(oid)

    def answer(self, ok: bool, value) -> bytes:
        """The pickled answer; a value that does not pickle is kept here and sent as a reference."""
        try:
            return pickle.dumps((ok, value))
        except (TypeError, AttributeError, pickle.PicklingError) as exc:
            if not ok:
                return pickle.dumps((False, RemoteError(f"{type(value).__name__}: {value}")))
            if isinstance(value, (list, tuple, dict)):   # a container of such objects: refused, not kept whole
                return pickle.dumps((False, RemoteError(f"answer does not pickle ({exc})")))
            return pickle.dumps((True, self._keep(value)))

    def handle(self, req):
        kind = req[0]
        if kind == "new":
            _, factory, args, kwargs = req
            module, _, name = factory.partition(":")
            fn = getattr(importlib.import_module(module), name)
            ref = self._keep(fn(*self._resolve(args), **self._resolve(kwargs)))
            self.made.append(ref.oid)
            return ref
        if kind == "get":
            value = getattr(self.objects[req[1]], req[2])
            return _CALLABLE if callable(value) else value
        if kind == "set":
            setattr(self.objects[req[1]], req[2], self._resolve(req[3]))
            return None
        if kind == "call":
            _, oid, name, args, kwargs = req
            return getattr(self.objects[oid], name)(*self._resolve(args), **self._resolve(kwargs))
        if kind == "exit":
            self.closing.set()
            return None
        raise ValueError(f"unknown request {kind!r}")

    def _plain(self, req) -> bool:
        """A request whose answer costs next to nothing and runs no code of a hosted object: a set
        of an attribute, a get of one that holds a number, a string or None (or of a method: its
        marker); not a property or another descriptor, nor on a class of Python code with
        __getattr__, __getattribute__ or __setattr__. Such a request is answered by whoever reads
        it; a get of a container or an object (whose pickling may take milliseconds, or find it
        does not pickle only at its end) goes to the worker."""
        if req[0] not in ("get", "set"):
            return False
        obj = self.objects.get(req[1])
        if obj is None:
            return True   # its KeyError goes back at once
        cls, name = type(obj), req[2]
        hooks = ("__getattr__", "__getattribute__") if req[0] == "get" else ("__setattr__",)
        if any(h in vars(k) for k in cls.__mro__ if k.__flags__ & _HEAPTYPE for h in hooks):
            return False
        attr = getattr(cls, name, None)
        if req[0] == "get" and isinstance(attr, _METHODS):
            return True
        if hasattr(type(attr), "__get__"):
            return False
        return req[0] == "set" or type(getattr(obj, name, None)) in _SCALARS

    def _run(self, conn, req) -> bool:
        """Answer ``req`` on ``conn``; False if the connection is gone."""
        try:
            answer = self.answer(True, self.handle(req))
        except BaseException as exc:  # noqa: BLE001 - every error goes back to the caller
            answer = self.answer(False, exc)
        try:
            conn.send_bytes(answer)
            return True
        except OSError:
            return False

    def _wake(self) -> None:
        try:
            os.write(self._wake_w, b"x")
        except BlockingIOError:
            pass   # a wake-up is pending already

    def add(self, conn) -> None:
        """A connection to read (a new one, or one back from its worker): any thread."""
        self.added.append(conn)
        self._wake()

    def _serve_ready(self, timeout: float, where: str) -> None:
        """One look at the connections (the caller holds ``reader``): each request read is
        answered here when plain, else handed to its connection's worker."""
        while self.added:
            self.selector.register(self.added.popleft(), selectors.EVENT_READ, True)
        for key, _ in self.selector.select(max(0.0, timeout)):
            if key.data is None:
                try:
                    os.read(self._wake_r, 512)
                except BlockingIOError:
                    pass
                continue
            conn = key.fileobj
            if where == "cycle" and not _arrived(conn):
                # multiprocessing sends a message over 16 kB (a reference chunk) as its header and then
                # its body: a reader here would wait for the sender's second write (milliseconds when
                # its thread waits for its GIL): the worker reads it
                self.selector.unregister(conn)
                self.workers[conn].put(_READ)
                continue
            try:
                req = conn.recv()
            except (EOFError, OSError):
                self._drop(conn)
                continue
            if self._plain(req):
                self.served[where] += 1
                if not self._run(conn, req):
                    self._drop(conn)
                continue
            self.selector.unregister(conn)   # its caller waits for this answer: nothing more comes
            self.workers[conn].put(req)

    def accept(self, conn) -> None:
        """A new connection (the accept thread): its worker, then its requests read. The worker is
        made here, not by the reader: a thread made by the cycle thread would inherit its real-time
        priority, and Thread.start() waits for the new thread to run."""
        jobs = self.workers[conn] = queue.SimpleQueue()
        os_thread.Thread(target=self._work, args=(conn, jobs), daemon=True, name="object-host").start()
        self.add(conn)

    def _drop(self, conn) -> None:
        try:
            self.selector.unregister(conn)
        except (KeyError, ValueError):
            pass
        jobs = self.workers.pop(conn, None)
        if jobs is not None:
            jobs.put(None)   # its worker ends
        conn.close()

    def _work(self, conn, jobs) -> None:
        """A connection's worker: its calls, one at a time; the connection back to the readers."""
        while (req := jobs.get()) is not None:
            if req is _READ:
                try:
                    req = conn.recv()
                except (EOFError, OSError):
                    break
            self.served["worker"] += 1
            if not self._run(conn, req):
                break
            self.add(conn)
        else:
            return   # dropped by a reader, which closed it
        self._drop(conn)   # the connection ended here (its owner's thread gone)

    def serve_io(self) -> None:
        """The I/O thread: reads the connections unless a serving thread does (and has lately)."""
        while not self.closing.is_set():
            if self.by_cycle and time.monotonic() - self.cycle_served_at < CYCLE_STALE_S:
                self.resume.wait(CYCLE_STALE_S)
                continue
            with self.reader:
                self._serve_ready(OWNER_CHECK_S, "io")

    # the serving thread's side (``serving()``)
    def serve_until(self, until: float) -> None:
        """Answer requests until ``until`` (monotonic s), blocked in select meanwhile (the GIL
        free); at least one look, so that a thread always late still answers what waits; returns
        at once if the I/O thread still reads (it stops at its next look)."""
        self.cycle_served_at = time.monotonic()
        if not self.by_cycle:
            self.resume.clear()
            self.by_cycle = True
            self._wake()
        if not self.reader.acquire(blocking=False):
            return
        try:
            while True:
                self._serve_ready(until - time.monotonic(), "cycle")
                if time.monotonic() >= until:
                    break
        finally:
            self.reader.release()

    def release(self) -> None:
        """The serving thread ends: the I/O thread reads again."""
        self.by_cycle = False
        self.resume.set()

    def close_all(self):
        for oid in reversed(self.made):
            close = getattr(self.objects[oid], "close", None)
            if callable(close):
                try:
                    close()
                except Exception as exc:  # noqa: BLE001 - close the others anyway
                    print(f"object_host: close of {type(self.objects[oid]).__name__} failed: {exc}",
                          file=sys.stderr)


def _arrived(conn) -> bool:
    """Whether the whole of the next message is in ``conn``'s socket (or it has ended: the read
    finds EOF at once). multiprocessing.connection's framing: a 4-byte big-endian length, then
    the body (-1 and an 8-byte length for bodies over 2 GiB)."""
    fd = conn.fileno()
    waiting = struct.unpack("i", fcntl.ioctl(fd, termios.FIONREAD, b"\0\0\0\0"))[0]
    if waiting == 0:
        return True   # readable and empty: the peer closed
    if waiting < 4:
        return False
    # a socket object over the connection's own descriptor, given back (detach) without closing it;
    # family, type and protocol given: one getsockname and the peek in the cycle thread (with a dup,
    # type and protocol looked up and a close: six system calls)
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM, 0, fd)
    try:
        size, = struct.unpack("!i", sock.recv(4, socket.MSG_PEEK))
    finally:
        sock.detach()
    return size >= 0 and waiting >= 4 + size


_SERVER: _Server | None = None   # this process's, when it is a host


def serving():
    """In a host process, its server for a real-time thread that answers requests in its idle
    time (``serve_until(monotonic s)``, ``release()``, ``served``); None in any other process."""
    return _SERVER


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    address, owner = argv[1], int(argv[2])   # argv[0], the host's name, is for ps and the benchmarks
    key = bytes.fromhex(sys.stdin.readline().strip())
    global _SERVER
    server = _SERVER = _Server(owner)
    signal.signal(signal.SIGTERM, lambda *_: server.closing.set())
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C reaches the owner, which closes this
    listener = Listener("\0" + address, family="AF_UNIX", authkey=key)

    def accept():
        while True:
            try:
                conn = listener.accept()
            except Exception:  # noqa: BLE001 - the listener closed, or a caller without the key
                if server.closing.is_set():
                    return
                continue
            server.accept(conn)
    os_thread.Thread(target=accept, daemon=True, name="object-host-accept").start()
    os_thread.Thread(target=server.serve_io, daemon=True, name="object-host-io").start()
    while not server.closing.wait(OWNER_CHECK_S):
        if os.getppid() != owner:
            print(f"object_host: owner {owner} gone; closing", file=sys.stderr)
            break
    server.close_all()   # the hosted bus cycle stops at its own priority (an orderly stop of the modules)
    leave_realtime.leave_fifo(all_threads=True)   # the threads' exits at normal priority (leave_realtime)
    listener.close()
    os._exit(0)   # daemon threads may sit in recv(): no interpreter teardown with them

