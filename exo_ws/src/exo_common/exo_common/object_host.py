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
its own, and the host serves each connection in a thread of its own, so a slow call (a CiA 402
walk, a recover) holds up no other thread's calls (the controller's reference keeps arriving).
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

import importlib
import os
import pickle
import secrets
import signal
import subprocess
import sys
import threading
from multiprocessing.connection import Client, Listener

from .polling import poll_until

OWNER_CHECK_S = 0.2       # the host looks at its parent this often
CONNECT_TIMEOUT_S = 60.0  # a fresh Python with numpy/scipy/canopen: seconds in the one-CPU UML guest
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
        return self.proc.poll() is None

    def check(self) -> None:
        """HostGone (with the exit status) if the host process has ended."""
        if not self.alive:
            raise HostGone(f"{self.name} process ended (exit {self.proc.returncode})")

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
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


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

    def serve(self, conn):
        with conn:
            while True:
                try:
                    req = conn.recv()
                except (EOFError, OSError):
                    return
                try:
                    answer = self.answer(True, self.handle(req))
                except BaseException as exc:  # noqa: BLE001 - every error goes back to the caller
                    answer = self.answer(False, exc)
                try:
                    conn.send_bytes(answer)
                except OSError:
                    return

    def close_all(self):
        for oid in reversed(self.made):
            close = getattr(self.objects[oid], "close", None)
            if callable(close):
                try:
                    close()
                except Exception as exc:  # noqa: BLE001 - close the others anyway
                    print(f"object_host: close of {type(self.objects[oid]).__name__} failed: {exc}",
                          file=sys.stderr)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    address, owner = argv[1], int(argv[2])   # argv[0], the host's name, is for ps and the benchmarks
    key = bytes.fromhex(sys.stdin.readline().strip())
    server = _Server(owner)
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
            threading.Thread(target=server.serve, args=(conn,), daemon=True, name="object-host").start()
    threading.Thread(target=accept, daemon=True, name="object-host-accept").start()
    while not server.closing.wait(OWNER_CHECK_S):
        if os.getppid() != owner:
            print(f"object_host: owner {owner} gone; closing", file=sys.stderr)
            break
    server.close_all()
    listener.close()
    os._exit(0)   # daemon threads may sit in recv(): no interpreter teardown with them

