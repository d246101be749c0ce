"""Test equipment for test_object_host.py, made in a host process: a thread that answers its host's
requests between its cycles, as the CAN driver's cycle thread does (object_host.serving())."""
import threading
import time

from exo_common import object_host


class ServingLoop:
    def __init__(self, period_s: float = 0.005):
        self.period_s = period_s
        self.value = 0
        self.loops = 0
        self.pause = False   # True: the loop goes on without serving, as a hung cycle would
        self.server = object_host.serving()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="serving-loop")
        self._thread.start()

    def _run(self):
        try:
            t = time.monotonic()
            while not self._stop.is_set():
                t += self.period_s
                if not self.pause:
                    self.server.serve_until(t)
                    self.loops += 1
                time.sleep(max(0.0, t - time.monotonic()))
        finally:
            self.server.release()

    @property
    def thread_name(self) -> str:
        """The thread that answers this property's get (a property runs code: never the loop)."""
        return threading.current_thread().name

    def served(self) -> dict:
        return dict(self.server.served)

    def stop(self):
        self._stop.set()
        self._thread.join(2.0)

    close = stop
