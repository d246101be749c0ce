"""exo_bringup.bag without ROS: splits by size and duration, metadata.yaml that a second reader
(rosbags' Reader, which follows metadata.yaml's file list) accepts, and recovery of a bag whose
writer process was SIGKILLed, read back with mcap's reader."""
import shutil
import signal
import subprocess
import sys
import textwrap

from mcap.reader import make_reader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from exo_bringup.bag import BagWriter, closed_bag_problem, qos, recover, unclosed

TS = get_typestore(Stores.ROS2_JAZZY)
Float64 = TS.types["std_msgs/msg/Float64"]


def cdr(x: float) -> bytes:
    return bytes(TS.serialize_cdr(Float64(data=x), "std_msgs/msg/Float64"))


def bag_of(path, n: int, **kw) -> BagWriter:
    """A BagWriter on ``path`` (``kw`` its splits) with messages 0 .. n-1 on /a at 100 Hz, open."""
    w = BagWriter(path, **kw)
    w.add_topic("/a", "std_msgs/msg/Float64")
    for i in range(n):
        w.write("/a", 10**18 + i * 10_000_000, cdr(i))
    return w


def read_all(bag):
    """(topic, log time, value) of every message, through metadata.yaml, with rosbags' Reader."""
    with Reader(bag) as reader:
        return [(c.topic, t, TS.deserialize_cdr(raw, c.msgtype).data) for c, t, raw in reader.messages()]


def test_split_by_duration_keeps_every_message(tmp_path):
    w = BagWriter(tmp_path / "walk", max_duration_s=1.0)
    w.add_topic("/a", "std_msgs/msg/Float64", [qos()])
    t0 = 1_700_000_000_000_000_000
    for i in range(350):                       # 3.49 s of 100 Hz
        w.write("/a", t0 + i * 10_000_000, cdr(i))
    w.close()
    files = sorted(p.name for p in (tmp_path / "walk").iterdir())
    assert files == ["metadata.yaml", "walk_0.mcap", "walk_1.mcap", "walk_2.mcap", "walk_3.mcap"]
    msgs = read_all(tmp_path / "walk")
    assert [v for _, _, v in msgs] == list(range(350))
    assert [t for _, t, _ in msgs] == [t0 + i * 10_000_000 for i in range(350)]
    with open(tmp_path / "walk" / "walk_1.mcap", "rb") as fh:   # each split 1 s of log time
        stats = make_reader(fh).get_summary().statistics
    assert stats.message_count == 100 and stats.message_end_time - stats.message_start_time == 990_000_000


def test_split_by_size_and_topic_added_late(tmp_path):
    w = BagWriter(tmp_path / "b", max_bytes=20_000)
    w.add_topic("/a", "std_msgs/msg/Float64")
    for i in range(1000):
        if i == 500:
            w.add_topic("/late", "std_msgs/msg/Float64", [qos("best_effort")])
        w.write("/a" if i < 500 or i % 2 else "/late", 10**18 + i, cdr(i))
    w.close()
    sizes = [p.stat().st_size for p in sorted((tmp_path / "b").glob("b_*.mcap"))]
    assert len(sizes) >= 3, sizes
    assert all(s < 40_000 for s in sizes), sizes    # 20 kB of messages + index and summary
    msgs = read_all(tmp_path / "b")
    assert len(msgs) == 1000 and {t for t, _, _ in msgs} == {"/a", "/late"}
    with Reader(tmp_path / "b") as reader:
        late = [c for c in reader.connections if c.topic == "/late"][0]
        assert late.ext.offered_qos_profiles[0].reliability.name == "BEST_EFFORT"


WRITER = textwrap.dedent("""
    import os, signal, sys, time
    from rosbags.typesys import Stores, get_typestore
    from exo_bringup.bag import BagWriter
    ts = get_typestore(Stores.ROS2_JAZZY); F = ts.types["std_msgs/msg/Float64"]
    w = BagWriter(sys.argv[1], max_duration_s=2.0, flush_period_s=0.05)
    w.add_topic("/a", "std_msgs/msg/Float64")
    for i in range(int(sys.argv[2])):
        w.write("/a", 10**18 + i * 10_000_000, bytes(ts.serialize_cdr(F(data=float(i)), "std_msgs/msg/Float64")))
        if i % 25 == 24:
            time.sleep(0.06)                 # a flush period passes: the next write flushes
    print(i, flush=True)
    os.kill(os.getpid(), signal.SIGKILL)   # no close: the last split has no summary, no metadata for it
""")


def test_recover_after_sigkill(tmp_path):
    bag = tmp_path / "killed"
    p = subprocess.run([sys.executable, "-c", WRITER, str(bag), "450"], capture_output=True, text=True)
    assert p.returncode == -signal.SIGKILL, p.stderr
    # 450 messages at 100 Hz, 2 s per split: walk_0, walk_1 closed; the third (400..449) was open
    assert (bag / "killed_2" / "killed_2.mcap").exists()
    assert len(read_all(bag)) == 400   # before recovery: the closed splits, through metadata.yaml
    report = recover(bag)
    n, why = report["recovered"]["killed_2.mcap"]
    assert why, "the killed file was read to a proper end: it was not torn"
    # everything up to the last flush is there: message 425 was flushed as it was written
    msgs = read_all(bag)
    values = [v for _, _, v in msgs]
    assert values == list(range(len(values))), "messages out of order or missing before the cut"
    assert 426 <= len(values) <= 450, len(values)
    assert report["info"]["message_count"] == len(values)
    assert not [p for p in bag.iterdir() if p.is_dir()], "split directories left behind"


def test_kill_between_split_close_and_metadata_rewrite(tmp_path):
    bag_of(tmp_path / "k", 300, max_duration_s=1.0).close()
    full = (tmp_path / "k" / "metadata.yaml").read_text()
    # what a kill right after k_2.mcap was moved up, before metadata.yaml was rewritten, leaves
    w2 = bag_of(tmp_path / "k2", 201, max_duration_s=1.0)   # message 200 opened k2_2; left open
    (tmp_path / "k" / "metadata.yaml").write_text((tmp_path / "k2" / "metadata.yaml").read_text()
                                                  .replace("k2_", "k_"))
    assert [p.name for p in unclosed(tmp_path / "k")] == ["k_2.mcap"]
    assert len(read_all(tmp_path / "k")) == 200
    report = recover(tmp_path / "k")
    assert report["recovered"] == {}          # no split was open: only the metadata was behind
    assert [v for _, _, v in read_all(tmp_path / "k")] == list(range(300))
    assert (tmp_path / "k" / "metadata.yaml").read_text() == full
    assert unclosed(tmp_path / "k") == [] and [p.name for p in unclosed(tmp_path / "k2")] == ["k2_2"]


def test_recorder_parameters_described_and_checked():
    from exo_common.param_file import package_config
    from exo_common.param_spec import specs_from_file
    from exo_bringup.bag import RECORDER_RULES
    specs = {s.name: s for s in specs_from_file(package_config("exo_bringup", "recorder.yaml"), RECORDER_RULES)}
    for s in specs.values():
        assert s.description and s.read_only == (s.name != "next_bag") and s.refusal(s.default) is None, s.name
    assert specs["next_bag"].refusal("walk_3.left-knee") is None
    for bad in ("../up", "a/b", ".hidden", "x" * 101):
        assert "letters, digits" in specs["next_bag"].refusal(bad), bad
    assert specs["topics"].refusal(["/exo/reference", "joint_states"]) is None   # absolute or relative
    for bad in ("~/private", "a//b", "with space", ""):
        assert specs["topics"].refusal(["reference", bad]).startswith("topics must be ROS topic names"), bad
    assert specs["flush_period_s"].refusal(0.0) == "must be > 0 s"


def test_the_bag_tools_say_what_is_there_instead_of_a_bag(tmp_path, capsys):
    from exo_bringup import bag_cli, bag_plot
    (tmp_path / "empty").mkdir()
    (tmp_path / "file.mcap").write_bytes(b"x")
    w = BagWriter(tmp_path / "open", flush_period_s=0.1)   # never closed: a killed recorder's bag
    w.add_topic("/t", "std_msgs/msg/String")
    cases = {tmp_path / "nonexistent": "no such directory", tmp_path / "empty": "holds no bag",
             tmp_path / "file.mcap": "is a file, not a bag", tmp_path / "open": "exo-bag recover"}
    for path, says in cases.items():
        for tool, argv in ((bag_plot.main, [str(path)]), (bag_cli.main, ["info", str(path)])):
            assert tool(argv) == 1
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and says in err[0] and "Traceback" not in err[0], (path, err)
    assert closed_bag_problem(tmp_path / "open").startswith(f"{tmp_path / 'open'} is not closed")


def test_a_removed_folder_counts_nothing_on_the_disk_whatever_flushes_after(tmp_path):
    w = bag_of(tmp_path / "gone", 20, flush_period_s=60.0)
    w.flush()
    assert w.flushed == {"/a": 20}
    shutil.rmtree(tmp_path / "gone")
    w.folder_removed()
    assert w.flushed == {}
    # the recorder's writer thread, which does not know yet, writes and flushes into the unlinked files
    w.write("/a", 10**18 + 20 * 10_000_000, cdr(20))
    w.flush()
    assert w.flushed == {}, "a flush after the removal counted messages on a disk that has none of them"
