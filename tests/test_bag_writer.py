"""BagWriter: the rosbag2 MCAP layout, checked with the mcap library and rosbags; splits; flushing;
refusing to overwrite; OS errors naming the file; crash recovery."""
import json
import os
import subprocess
import sys
import textwrap

import pytest
import yaml
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import Reader as Rosbag2Reader
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.msg import get_types_from_msg

from bag_samples import ROTOR_STATE, START_NS, TOPICS, as_plain, encoder, rosbags_read, rotor_state, write_sample
from grstab.bag import BagError, BagReader, BagWriter, message_definition, recover
from grstab.bag.qos import parse_profiles

DELIMITER = "\n" + "=" * 80 + "\n"


def _summary(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        return reader.get_header(), reader.get_summary(), list(reader.iter_metadata())


def test_layout_follows_rosbag2_mcap_plugin(tmp_path):
    bag = tmp_path / "run"
    with BagWriter(bag) as writer:
        written = write_sample(writer)
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run_0.mcap"]
    header, summary, records = _summary(bag / "run_0.mcap")
    assert header.profile == "ros2" and header.library.startswith("grstab-bag ")
    assert summary.statistics.message_count == len(written)
    assert summary.chunk_indexes and {c.compression for c in summary.chunk_indexes} == {"zstd"}
    assert all(c.message_index_length > 0 for c in summary.chunk_indexes)
    assert {s.name for s in summary.schemas.values()} == {t for t, *_ in TOPICS.values()}
    for channel in summary.channels.values():
        type_name, qos, _, _ = TOPICS[channel.topic]
        schema = summary.schemas[channel.schema_id]
        assert channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
        assert schema.data.decode() == message_definition(type_name).text
        assert set(channel.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        assert parse_profiles(channel.metadata["offered_qos_profiles"]) == qos
        assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
    # the rosbag2 metadata record: the bag's metadata as rosbag2's MCAP plugin serialises it
    (record,) = records
    assert record.name == "rosbag2" and set(record.metadata) == {"serialized_metadata"}
    stored = yaml.safe_load(record.metadata["serialized_metadata"])
    assert stored == yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def test_type_hashes_match_rosbags_independent_rihs01(tmp_path):
    with BagWriter(tmp_path / "b") as writer:
        write_sample(writer, duration_s=1.0)
    _, summary, _ = _summary(tmp_path / "b" / "b_0.mcap")
    store = get_typestore(Stores.EMPTY)
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        store.register(get_types_from_msg(schema.data.decode(), schema.name))
        assert store.hash_rihs01(schema.name) == channel.metadata["topic_type_hash"], channel.topic


def test_schema_has_every_dependency_once_in_rosbag2_order():
    text = message_definition("diagnostic_msgs/msg/DiagnosticArray").text
    parts = text.split(DELIMITER)
    assert parts[0].startswith("# This message is used to send diagnostic information")
    assert [p.splitlines()[0] for p in parts[1:]] == [
        "MSG: diagnostic_msgs/DiagnosticStatus", "MSG: diagnostic_msgs/KeyValue", "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time"]


def test_rosbags_decodes_every_message_with_qos(tmp_path):
    with BagWriter(tmp_path / "b", compression="lz4") as writer:
        written = write_sample(writer)
    seen = rosbags_read(tmp_path / "b")
    assert set(seen) == set(TOPICS)
    for topic, (type_name, qos, _, _) in TOPICS.items():
        expected = [m for t, _, m in written if t == topic]
        assert seen[topic]["type"] == type_name and seen[topic]["count"] == len(expected)
        assert [q.durability.name.lower() for q in seen[topic]["qos"]] == [q.durability for q in qos]
        assert [q.reliability.name.lower() for q in seen[topic]["qos"]] == [q.reliability for q in qos]
        assert [as_plain(m) for m in seen[topic]["messages"]] == [as_plain(m) for m in expected]


@pytest.mark.parametrize("split", [{"max_file_size": 20_000, "compression": "none"}, {"max_file_duration_s": 0.5}])
def test_split_files_form_one_bag(tmp_path, split):
    bag = tmp_path / "s"
    with BagWriter(bag, chunk_size=4096, **split) as writer:
        written = write_sample(writer)
    files = list(bag.glob("*.mcap"))
    assert len(files) >= 3
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == [f"s_{i}.mcap" for i in range(len(files))]
    assert sum(f["message_count"] for f in info["files"]) == len(written)
    for i, entry in enumerate(info["files"]):
        _, summary, _ = _summary(bag / entry["path"])
        assert summary.statistics.message_count == entry["message_count"]
        assert {c.topic for c in summary.channels.values()} == set(TOPICS)  # every file is self-contained
        if "max_file_duration_s" in split:
            assert entry["duration"]["nanoseconds"] < 0.5e9
        if "max_file_size" in split:  # the data section (chunks and their indexes) stays within the limit
            data_end = max(c.chunk_start_offset + c.chunk_length + c.message_index_length
                           for c in summary.chunk_indexes)
            assert data_end <= 20_000 + 1_000  # + at most the last message and a chunk's framing
    with Rosbag2Reader(bag) as reader:
        assert reader.message_count == len(written)
        assert sum(1 for _ in reader.messages()) == len(written)
    seen = rosbags_read(bag)
    assert [as_plain(m) for m in seen["/gr/rotor_state"]["messages"]] == [
        as_plain(m) for t, _, m in written if t == "/gr/rotor_state"]


def _on_disk_messages(path):
    """Log times of the messages in the complete chunks of a file that is still being written."""
    times = []
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Message):
                    times.append(record.log_time)
        except EndOfFile:  # no footer yet: the stream ends after the last complete chunk
            pass
    return times


def test_chunk_goes_to_disk_once_its_oldest_message_is_flush_interval_old(tmp_path):
    writer = BagWriter(tmp_path / "f", flush_interval_s=1.0)
    writer.add_topic("/gr/rotor_state", ROTOR_STATE)
    encode = encoder(ROTOR_STATE)
    path = writer.files[0]
    for i in range(10):  # 0.0 .. 0.9 s: nothing is due yet
        writer.write("/gr/rotor_state", encode(rotor_state(i)), START_NS + i * 100_000_000)
    assert _on_disk_messages(path) == []
    writer.write("/gr/rotor_state", encode(rotor_state(10)), START_NS + 1_000_000_000)
    assert len(_on_disk_messages(path)) == 11
    writer.write("/gr/rotor_state", encode(rotor_state(11)), START_NS + 1_100_000_000)
    assert not writer.flush_if_due(START_NS + 2_000_000_000)  # 0.9 s old
    assert writer.flush_if_due(START_NS + 2_100_000_000)  # idle, but 1 s old
    assert len(_on_disk_messages(path)) == 12
    writer.close()


def test_refuses_to_overwrite(tmp_path):
    bag = tmp_path / "old"
    bag.mkdir()
    (bag / "keep.txt").write_text("precious")
    with pytest.raises(FileExistsError, match="refusing to overwrite"):
        BagWriter(bag)
    assert [p.name for p in bag.iterdir()] == ["keep.txt"] and (bag / "keep.txt").read_text() == "precious"


def test_unwritable_location_is_an_os_error_naming_the_path(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(OSError, match=str(tmp_path / "file")):
        BagWriter(tmp_path / "file" / "bag")


def test_misuse_is_a_bag_error(tmp_path):
    with pytest.raises(BagError, match="compression"):
        BagWriter(tmp_path / "a", compression="gzip")
    writer = BagWriter(tmp_path / "b")
    writer.add_topic("/x", ROTOR_STATE)
    with pytest.raises(BagError, match="already in the bag"):
        writer.add_topic("/x", ROTOR_STATE)
    with pytest.raises(BagError, match="not added"):
        writer.write("/y", b"", START_NS)
    with pytest.raises(BagError, match="not installed"):
        writer.add_topic("/z", "no_such_msgs/msg/Thing")
    writer.close()
    with pytest.raises(BagError, match="closed"):
        writer.write("/x", b"", START_NS)


CHILD = textwrap.dedent("""
    import json, os, resource, signal, sys
    sys.path.insert(0, {tests!r})
    from bag_samples import ROTOR_STATE, START_NS, encoder, rotor_state
    from grstab.bag import BagWriter
    writer = BagWriter({bag!r}, chunk_size=4096, flush_interval_s=0.05, **json.loads(sys.argv[2]))
    writer.add_topic("/gr/rotor_state", ROTOR_STATE)
    encode = encoder(ROTOR_STATE)
    mode = sys.argv[1]
    if mode == "full":  # a file size limit makes the kernel refuse writes (EFBIG), as a full disk would (ENOSPC)
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (40_000, 40_000))
    for i in range(2000):
        try:
            writer.write("/gr/rotor_state", encode(rotor_state(i)), START_NS + i * 10_000_000)
        except OSError as exc:
            print(exc)
            print(i)
            sys.exit(3)
        if mode.startswith("kill") and i == 1000:
            print(i)
            sys.stdout.flush()
            os.kill(os.getpid(), signal.SIGKILL)
""")


def _child(tmp_path, mode, **writer_kwargs):
    bag = tmp_path / mode
    code = CHILD.format(tests=os.path.dirname(__file__), bag=str(bag))
    done = subprocess.run([sys.executable, "-c", code, mode, json.dumps(writer_kwargs)], capture_output=True,
                          text=True, timeout=120)
    return bag, done


def test_full_disk_is_reported_with_the_file_and_flushed_data_survives(tmp_path):
    bag, done = _child(tmp_path, "full")
    assert done.returncode == 3, done.stderr
    message, failed_at = done.stdout.splitlines()
    assert "File too large" in message and str(bag / "full_0.mcap") in message
    report = recover(bag)
    with BagReader(bag) as reader:
        recovered = [m.message.lag_angle[0] for m in reader.messages()]
    assert report[0].rewritten and 0 < len(recovered) <= int(failed_at)
    assert recovered == pytest.approx([0.01 * i for i in range(len(recovered))])


def test_killed_writer_loses_at_most_the_open_chunk(tmp_path):
    bag, done = _child(tmp_path, "kill")
    assert done.returncode == -9
    killed_at = int(done.stdout.split()[-1])
    assert not (bag / "metadata.yaml").exists()
    with pytest.raises(BagError, match="recover"):
        BagReader(bag)
    (report,) = recover(bag)
    assert report.rewritten and (bag / "kill_0.mcap.unfinished").exists()
    with BagReader(bag) as reader:
        times = [m.log_time_ns for m in reader.messages()]
    # flush_interval_s=0.05 at 10 ms per message: at most the last 5 messages are in the open chunk
    assert times == [START_NS + i * 10_000_000 for i in range(len(times))]
    assert killed_at + 1 - len(times) <= 5
    assert rosbags_read(bag)["/gr/rotor_state"]["count"] == len(times)


def test_recover_keeps_finished_split_files_and_custom_data(tmp_path):
    bag, done = _child(tmp_path, "kill_split", max_file_duration_s=3.0, custom_data={"scenario": "drift"})
    assert done.returncode == -9
    report = recover(bag)
    assert [(r.path.name, r.rewritten) for r in report] == [
        ("kill_split_0.mcap", False), ("kill_split_1.mcap", False), ("kill_split_2.mcap", False),
        ("kill_split_3.mcap", True)]
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["custom_data"] == {"scenario": "drift"}
    assert info["message_count"] == sum(r.message_count for r in report) >= 996


def test_reindexing_a_finished_bag_reproduces_its_metadata(tmp_path):
    bag = tmp_path / "r"
    with BagWriter(bag, max_file_duration_s=0.6, custom_data={"k": "v"}) as writer:
        write_sample(writer)
    original = (bag / "metadata.yaml").read_text()
    assert not any(r.rewritten for r in recover(bag))
    assert yaml.safe_load((bag / "metadata.yaml").read_text()) == yaml.safe_load(original)


def test_write_message_serializes_what_rclpy_reads(tmp_path):
    from gr_stability_msgs.msg import RotorState
    from rclpy.serialization import deserialize_message

    ros_msg = RotorState(azimuth=1.25, omega=31.0, lag_angle=[0.1, 0.2, 0.3], lag_rate=[1.0, 2.0, 3.0],
                         lag_acceleration=[-1.0, 0.0, 1.0], hub_displacement=[0.01, 0.02])
    ros_msg.header.frame_id = "rotor_hub"
    ros_msg.header.stamp.sec = 7
    with BagWriter(tmp_path / "m") as writer:
        writer.add_topic("/gr/rotor_state", ROTOR_STATE)
        writer.write_message("/gr/rotor_state", ros_msg, START_NS)
        writer.write_message("/gr/rotor_state", rotor_state(3), START_NS + 1)
        with pytest.raises(BagError, match="cannot serialize"):
            writer.write_message("/gr/rotor_state", {**rotor_state(4), "omega": "fast"}, START_NS + 2)
        incomplete = {k: v for k, v in rotor_state(4).items() if k != "lag_rate"}
        with pytest.raises(BagError, match="has no field 'lag_rate'"):
            writer.write_message("/gr/rotor_state", incomplete, START_NS + 2)
    with BagReader(tmp_path / "m") as reader:
        first, second = reader.messages(decode=True)
    assert deserialize_message(first.data, RotorState) == ros_msg  # rclpy's own CDR decoder agrees
    assert second.data == encoder(ROTOR_STATE)(rotor_state(3))
    assert second.message.lag_angle == rotor_state(3)["lag_angle"]
