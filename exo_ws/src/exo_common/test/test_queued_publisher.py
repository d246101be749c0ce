"""ros_io.QueuedPublisher: the real-time side never blocks; a full queue drops its oldest entries
and counts them; what is queued is published in order by its own thread."""
import threading
import time

from exo_common.ros_io import QueuedPublisher


def test_in_order_and_off_the_caller_thread():
    got, threads = [], set()
    q = QueuedPublisher("t", depth=100).start()
    for i in range(50):
        q.put(lambda d: (got.append(d), threads.add(threading.current_thread().name)), i)
    q.wake()
    end = time.monotonic() + 2
    while len(got) < 50 and time.monotonic() < end:
        time.sleep(0.01)
    q.close()
    assert got == list(range(50)) and threads == {"t-publish"} and q.dropped == 0


def test_a_blocked_publisher_never_blocks_put_and_drops_the_oldest():
    release, got = threading.Event(), []

    def slow(d):
        release.wait(5)
        got.append(d)

    q = QueuedPublisher("t", depth=10).start()
    q.put(slow, -1)
    q.wake()
    time.sleep(0.05)                  # the thread is now stuck in slow(-1)
    t0 = time.monotonic()
    for i in range(100):
        q.put(slow, i)
        q.wake()
    assert time.monotonic() - t0 < 0.05   # 100 puts while the publisher is blocked
    assert q.dropped == 90 and q.queued == 10
    release.set()
    q.close()
    assert got == [-1, *range(90, 100)]
