"""The model node's /exo/reference messages (model_node.ChunkMessages, which builds each point's
message once) against messages built whole from each chunk, field by field, over a walk with a
stall and a clock stepping back."""
from exo_common.ros_io import stamp_msg
from builtin_interfaces.msg import Duration
from exo_model.model_node import ChunkMessages
from exo_model.reference_stream import ReferenceStream
from exo_model.walk import WalkReference
from trajectory_msgs.msg import JointTrajectoryPoint

T0 = 1.7e9 + 0.3617


def whole(c):
    """The message's points built from nothing: (positions, velocities, accelerations, effort, time_from_start)."""
    return [(list(c.position[k]), list(c.velocity[k]), list(c.acceleration[k]), list(c.effort[k]),
             stamp_msg(c.t[k], Duration)) for k in range(len(c.t))]


def fields(p: JointTrajectoryPoint):
    return (list(p.positions), list(p.velocities), list(p.accelerations), list(p.effort), p.time_from_start)


def test_each_message_is_its_chunk_whole():
    stream, messages = ReferenceStream(WalkReference(), 0.4, 0.01, 0.01), ChunkMessages()
    stream.walk.start()
    times = [T0 + i / 50.0 for i in range(300)]
    times += [times[-1] + 3.0 + i / 50.0 for i in range(30)]    # stalled 3 s
    times += [times[-1] - 0.5 + i / 50.0 for i in range(30)]    # the clock stepped back 0.5 s
    built = 0
    for now in times:
        c = stream.chunk(now)
        msg = messages.message(c)
        assert list(msg.joint_names) == list(c.joints)
        assert msg.header.stamp == stamp_msg(c.start)
        assert [fields(p) for p in msg.points] == whole(c), now
        built = max(built, len(messages._points))
    assert len(msg.points) == 41 and built <= 42   # no point kept beyond the chunk (and one stepped back)
