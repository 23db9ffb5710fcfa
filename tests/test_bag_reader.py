"""BagReader: topics, log-time order, filtering, and a one-line BagError for every kind of bad bag."""
import random
import shutil
import subprocess
import sys

import pytest
import yaml

from bag_samples import LCE, ROTOR_STATE, START_NS, TOPICS, as_plain, encoder, rotor_state, write_sample
from grstab.bag import BagError, BagReader, BagWriter, MessageDefinition, message_definition


@pytest.fixture(scope="module")
def sample_bag(tmp_path_factory):
    bag = tmp_path_factory.mktemp("reader") / "sample"
    with BagWriter(bag, chunk_size=2048, max_file_duration_s=0.7) as writer:
        written = write_sample(writer)
    return bag, written


def test_topics_types_qos_counts(sample_bag):
    bag, written = sample_bag
    with BagReader(bag) as reader:
        assert len(reader.files) >= 2
        for topic, (type_name, qos, _, _) in TOPICS.items():
            info = reader.topics[topic]
            assert (info.type, info.offered_qos_profiles) == (type_name, qos)
            assert info.message_count == sum(1 for t, _, _ in written if t == topic)
            assert info.type_description_hash == message_definition(type_name).type_hash
        assert reader.message_count == len(written)
        assert (reader.start_ns, reader.end_ns) == (written[0][1], written[-1][1])
        assert reader.schema("/diagnostics") == message_definition(TOPICS["/diagnostics"][0]).text


def test_messages_decoded_in_log_time_order_across_files(sample_bag):
    bag, written = sample_bag
    with BagReader(bag) as reader:
        got = list(reader.messages())
    assert [m.log_time_ns for m in got] == sorted(m[1] for m in written)
    by_topic = {t: [as_plain(vars_tree(m.message)) for m in got if m.topic == t] for t in TOPICS}
    for topic in TOPICS:
        assert by_topic[topic] == [as_plain(m) for t, _, m in written if t == topic]


def vars_tree(message):
    """An mcap_ros2-decoded message as nested dicts (its attributes are the .msg fields)."""
    if hasattr(message, "__slots__") or hasattr(message, "__dict__"):
        names = getattr(message, "__slots__", None) or vars(message)
        return {n: vars_tree(getattr(message, n)) for n in names}
    if isinstance(message, list):
        return [vars_tree(v) for v in message]
    return message


def test_topic_filter_and_raw_bytes(sample_bag):
    bag, written = sample_bag
    with BagReader(bag) as reader:
        raw = list(reader.messages(["/gr/stability/lce", "/gr/sim/truth"], decode=False))
    assert {m.topic for m in raw} == {"/gr/stability/lce", "/gr/sim/truth"}
    assert all(m.message is None for m in raw)
    expected = [encoder(TOPICS[t][0])(m) for t, _, m in written if t in ("/gr/stability/lce", "/gr/sim/truth")]
    assert [m.data for m in raw] == expected


def test_single_mcap_file_and_out_of_order_log_times(tmp_path):
    bag = tmp_path / "o"
    order = [5, 1, 4, 2, 3, 0]
    with BagWriter(bag, chunk_size=300) as writer:  # several chunks with overlapping time ranges
        writer.add_topic("/gr/rotor_state", ROTOR_STATE)
        for i in order:
            writer.write("/gr/rotor_state", encoder(ROTOR_STATE)(rotor_state(i)), START_NS + i)
    with BagReader(bag / "o_0.mcap") as reader:
        assert reader.topics["/gr/rotor_state"].message_count == 6
        assert [m.log_time_ns - START_NS for m in reader.messages()] == sorted(order)


def test_missing_topic_is_reported_before_reading(sample_bag):
    with BagReader(sample_bag[0]) as reader:
        with pytest.raises(BagError, match=r"no topic /gr/nope \(it has: /gr/rotor_state"):
            reader.messages(["/gr/rotor_state", "/gr/nope"])


def copy_bag(bag, tmp_path, name="bad"):
    """A copy of ``bag`` named ``name`` (files and metadata.yaml renamed as rosbag2 names them)."""
    target = tmp_path / name
    shutil.copytree(bag, target)
    for path in target.glob(f"{bag.name}_*.mcap"):
        path.rename(target / path.name.replace(bag.name, name))
    meta = target / "metadata.yaml"
    meta.write_text(meta.read_text().replace(f"{bag.name}_", f"{name}_"))
    return target


def _read_all(path):
    with BagReader(path) as reader:
        for _ in reader.messages():
            pass


def _edit_metadata(bag, edit):
    doc = yaml.safe_load((bag / "metadata.yaml").read_text())
    edit(doc["rosbag2_bagfile_information"])
    (bag / "metadata.yaml").write_text(yaml.safe_dump(doc))


def test_not_a_bag(tmp_path):
    with pytest.raises(BagError, match="does not exist"):
        BagReader(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="is not a bag: it has no metadata.yaml and no .mcap file"):
        BagReader(tmp_path / "empty")
    (tmp_path / "killed").mkdir()
    (tmp_path / "killed" / "killed_0.mcap").write_bytes(b"\x89MCAP0\r\n")
    with pytest.raises(BagError, match="no metadata.yaml"):
        BagReader(tmp_path / "killed")
    (tmp_path / "text.mcap").write_text("hello, not an MCAP file at all\n" * 10)
    with pytest.raises(BagError, match=r"is not an MCAP file \(it does not start with the MCAP magic\)") as err:
        BagReader(tmp_path / "text.mcap")
    assert "recover" not in str(err.value)  # not a killed recording: no hint to recover it
    (tmp_path / "short.mcap").write_bytes(b"\x89MCAP0\r\n")
    with pytest.raises(BagError, match="not a complete MCAP file"):
        BagReader(tmp_path / "short.mcap")


def test_truncated_file_points_to_recover(sample_bag, tmp_path):
    bag = copy_bag(sample_bag[0], tmp_path)
    path = bag / "bad_0.mcap"
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(BagError, match="recover"):
        BagReader(bag)


def test_bad_metadata(sample_bag, tmp_path):
    bag = copy_bag(sample_bag[0], tmp_path, "a")
    _edit_metadata(bag, lambda info: info["topics_with_message_count"][0].update(message_count=999))
    with pytest.raises(BagError, match="not valid rosbag2 metadata"):
        BagReader(bag)
    bag = copy_bag(sample_bag[0], tmp_path, "b")
    (bag / "b_1.mcap").unlink()
    with pytest.raises(BagError, match="does not exist"):
        BagReader(bag)
    bag = copy_bag(sample_bag[0], tmp_path, "c")
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    with pytest.raises(BagError, match="not valid YAML"):
        BagReader(bag)

    def move_count(info):  # consistent totals, but not what the files hold
        entries = info["topics_with_message_count"]
        entries[0]["message_count"] -= 1
        entries[1]["message_count"] += 1
    bag = copy_bag(sample_bag[0], tmp_path, "d")
    _edit_metadata(bag, move_count)
    with pytest.raises(BagError, match="metadata.yaml says /gr/rotor_state has 199 messages"):
        BagReader(bag)


def test_wrong_schema_is_reported_on_decode(tmp_path):
    bag = tmp_path / "w"
    lce = message_definition(LCE)
    wrong = MessageDefinition(ROTOR_STATE, lce.text, lce.type_hash)  # RotorState data, LyapunovSpectrum schema
    with BagWriter(bag) as writer:
        writer.add_topic("/gr/rotor_state", ROTOR_STATE, definition=wrong)
        writer.write("/gr/rotor_state", encoder(ROTOR_STATE)(rotor_state(0))[:40], START_NS)
    with BagReader(bag) as reader:
        list(reader.messages(decode=False))  # the bytes themselves are intact
        with pytest.raises(BagError, match="does not decode with its schema"):
            list(reader.messages())


def test_unparsable_schema(tmp_path):
    bag = tmp_path / "u"
    bad = MessageDefinition("gr_stability_msgs/msg/RotorState", "float64 x y z = what\n[[[\n", "")
    with BagWriter(bag) as writer:
        writer.add_topic("/x", ROTOR_STATE, definition=bad)
        writer.write("/x", b"\x00\x01\x00\x00", START_NS)
    with BagReader(bag) as reader:
        with pytest.raises(BagError, match="cannot be parsed"):
            list(reader.messages())


def test_corrupt_bytes_never_escape_as_other_errors(sample_bag, tmp_path):
    """Single-byte corruptions all over a file: either the bag still reads, or BagError."""
    source = sample_bag[0] / f"{sample_bag[0].name}_0.mcap"
    data = source.read_bytes()
    rng = random.Random(5)
    outcomes = set()
    for k in range(60):
        corrupt = bytearray(data)
        corrupt[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        path = tmp_path / f"c{k}.mcap"
        path.write_bytes(bytes(corrupt))
        try:
            _read_all(path)
            outcomes.add("read")
        except BagError as exc:
            assert "\n" not in str(exc)
            outcomes.add("error")
    assert "error" in outcomes  # corruptions were detected (chunk CRCs, framing)


def test_cli_prints_one_line_and_exits_2(tmp_path, sample_bag):
    (tmp_path / "junk.mcap").write_bytes(b"\x00" * 100)
    done = subprocess.run([sys.executable, "-m", "grstab.bag", "info", str(tmp_path / "junk.mcap")],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.count("\n") == 1 and done.stderr.startswith("grstab.bag: ") and "Traceback" not in done.stderr
    done = subprocess.run([sys.executable, "-m", "grstab.bag", "info", str(sample_bag[0])],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "/gr/rotor_state" in done.stdout and "200" in done.stdout
