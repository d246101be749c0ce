"""Whose references the controller obeys: one publisher's stream, taken at enable (rclpy-free).

Anyone in the ROS domain can publish a well-formed JointTrajectory on /exo/reference: a second
model node started by mistake, a test tool, any process. While the controller drives (from enable
until it is disabled, faults or is stopped) it takes references from one stream only, the one the
first reference after the enable came in.

A stream is told by the middleware's per-publisher sample sequence number (the message info's
``publication_sequence_number``: 1, 2, 3 ... per DataWriter). rclpy 7.1 (Jazzy) gives no publisher
GID with a message, so this is the identity a subscriber has: a message is taken when its number
continues the stream, ``last < n <= last + max_gap`` (a few lost messages allowed). A publisher
that starts later begins at 1 and is refused; one that had published before the enable is refused
unless its count happens to lie just above the stream's. What this does not stop: a publisher that
deliberately runs its count into the window. Only SROS2 access control (DDS security) keeps others
from publishing at all (docs/architecture.md: the graph's threat).

Before the first enable, and while disabled, every well-formed reference is taken (no torque is
commanded then; the first one after an enable decides).
"""
from __future__ import annotations

MAX_GAP = 25   # messages: 0.5 s of the model node's 50 Hz may be lost before a stream is not ours


class ReferenceSource:
    def __init__(self, max_gap: int = MAX_GAP):
        self.max_gap = int(max_gap)
        self.locked = False     # a stream is taken (or will be by the next message)
        self.last = None        # its last sequence number; None: the next message takes the lock
        self.refused = 0        # messages refused as not of the stream, since start
        self.unnumbered = 0     # messages without a sequence number (an rmw that gives none): taken

    def lock(self) -> None:
        """At enable: the next message's stream is the one obeyed."""
        self.locked, self.last = True, None

    def release(self) -> None:
        """At disable, fault or stop: any stream again until the next enable."""
        self.locked, self.last = False, None

    def admit(self, seq: int | None) -> str | None:
        """None if the message of sequence number ``seq`` is to be taken, else why not (one line)."""
        if seq is None:
            self.unnumbered += 1
            return None
        if not self.locked:
            return None
        if self.last is None or self.last < seq <= self.last + self.max_gap:
            self.last = seq
            return None
        self.refused += 1
        return (f"message #{seq} is not of the stream taken at enable (last #{self.last}): a second "
                "publisher on the reference topic")
