"""Damaged bags: `grstab bag check` and `bag info` find the damage (exit code 1) and say what and which log
times; `grstab bag recover` salvages every intact chunk into a readable bag (grstab's reader and
rosbags) and counts what was lost; single .mcap paths, renamed bags and empty bags get clear answers."""
import argparse
import io
import json
import shutil
import subprocess
import sys

import pytest
import yaml
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import Reader as Rosbag2Reader

from bag_samples import TOPICS, rosbags_read, write_sample
from grstab.bag import BagError, BagReader, BagWriter, recover
from grstab.bag.__main__ import main as bag_main
from grstab.cli import plot
from ros_helpers import isolated_ros_env, start_node
from test_bag_reader import copy_bag


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    """A one-file bag of small chunks, and what each chunk holds (read with the mcap library)."""
    bag = tmp_path_factory.mktemp("damage") / "sample"
    with BagWriter(bag, chunk_size=2048) as writer:
        write_sample(writer)
    return bag, _chunks(bag / "sample_0.mcap")


def _chunks(path):
    data = path.read_bytes()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    topics = {c.id: c.topic for c in summary.channels.values()}
    out = []
    for index in summary.chunk_indexes:
        start = index.chunk_start_offset
        messages = []
        try:
            for r in StreamReader(io.BytesIO(data[start:start + index.chunk_length]), skip_magic=True).records:
                if isinstance(r, Message):
                    messages.append((topics[r.channel_id], r.log_time, r.data))
        except EndOfFile:
            pass
        out.append({"index": index, "messages": messages})
    return out


def _all(chunks):
    return sorted(m for c in chunks for m in c["messages"])


def _read(path):
    with BagReader(path) as reader:
        return sorted((m.topic, m.log_time_ns, m.data) for m in reader.messages())


def _flip(path, position, bit=3):
    data = bytearray(path.read_bytes())
    data[position] ^= 1 << bit
    path.write_bytes(bytes(data))


def _summary_start(path):
    data = path.read_bytes()
    return int.from_bytes(data[-8 - 20:-8 - 12], "little")


def _run(capsys, *argv):
    """``grstab bag ARGV...`` (grstab.cli.bag hands its arguments to grstab.bag's command)."""
    assert argv[0] == "bag"
    code = bag_main(list(argv[1:]))
    out, err = capsys.readouterr()
    return code, out, err


def test_flipped_bit_in_a_chunk_is_found_and_everything_else_salvaged(sample, tmp_path, capsys):
    bag = copy_bag(sample[0], tmp_path)
    chunks = sample[1]
    hit = chunks[2]["index"]
    _flip(bag / "bad_0.mcap", hit.chunk_start_offset + hit.chunk_length // 2)
    with pytest.raises(BagError, match="corrupt.*grstab bag check"):
        _read(bag)

    code, out, _ = _run(capsys, "bag", "info", str(bag))
    assert code == 1 and "integrity: DAMAGED" in out  # info used to say nothing and exit 0
    code, out, _ = _run(capsys, "bag", "check", str(bag))
    times = f"log time {hit.message_start_time / 1e9:.3f}-{hit.message_end_time / 1e9:.3f} s"
    assert code == 1 and f"chunk at byte {hit.chunk_start_offset}, {times}" in out and "CRC mismatch" in out
    code, out, _ = _run(capsys, "bag", "check", "--json", str(bag))
    (damage,) = [d for d in json.loads(out)["files"][0]["damage"] if d["what"] == "chunk"]
    assert (damage["start_ns"], damage["end_ns"]) == (hit.message_start_time, hit.message_end_time)

    code, out, _ = _run(capsys, "bag", "recover", str(bag))
    lost = len(chunks[2]["messages"])
    total = len(_all(chunks))
    assert code == 0 and f"{total - lost} messages salvaged, {lost} lost; lost {times}" in out
    assert (bag / "bad_0.mcap.damaged").exists()
    kept = _all([c for i, c in enumerate(chunks) if i != 2])
    assert _read(bag) == kept  # every message of the other chunks, byte for byte
    seen = rosbags_read(bag)  # and the independent reader decodes all of it
    assert sum(len(v["messages"]) for v in seen.values()) == len(kept)
    assert _run(capsys, "bag", "check", str(bag))[0] == 0


def test_damaged_summary_is_rebuilt_from_the_data_section(sample, tmp_path, capsys):
    bag = copy_bag(sample[0], tmp_path)
    path = bag / "bad_0.mcap"
    start = _summary_start(path)
    data = path.read_bytes()
    channel_at = data.index(b"\x04", start)
    while int.from_bytes(data[channel_at + 9:channel_at + 11], "little") != 2:  # the summary's channel 2 record
        channel_at = data.index(b"\x04", channel_at + 1)
    _flip(path, channel_at + 9, 2)  # channel id 2 -> 6 in the summary only
    with pytest.raises(BagError, match="summary section is damaged"):
        BagReader(bag)
    assert _run(capsys, "bag", "check", str(bag))[0] == 1
    code, out, _ = _run(capsys, "bag", "info", str(bag))  # unreadable as it is: info says why
    assert code == 1 and "summary at byte" in out and "summary CRC mismatch" in out
    code, out, err = _run(capsys, "bag", "recover", str(bag))  # used to fail: topic has more than one channel
    assert code == 0, err
    assert "0 lost" in out and "also damaged, and rebuilt: summary" in out
    assert _read(bag) == _all(sample[1])
    assert sum(v["count"] for v in rosbags_read(bag).values()) == len(_all(sample[1]))


def test_broken_length_field_costs_one_chunk(sample, tmp_path):
    bag = copy_bag(sample[0], tmp_path)
    hit = sample[1][1]["index"]
    _flip(bag / "bad_0.mcap", hit.chunk_start_offset + 6, 1)  # a high byte of the chunk's record length
    (report,) = recover(bag)
    assert report.rewritten and report.lost_count == len(sample[1][1]["messages"])
    assert _read(bag) == _all([c for i, c in enumerate(sample[1]) if i != 1])  # the chunks after it too


def test_truncated_file_counts_what_was_lost_from_metadata_yaml(sample, tmp_path):
    bag = copy_bag(sample[0], tmp_path)
    path = bag / "bad_0.mcap"
    cut = sample[1][4]["index"]
    path.write_bytes(path.read_bytes()[:cut.chunk_start_offset + 10])
    (report,) = recover(bag)
    kept = _all(sample[1][:4])
    assert report.message_count == len(kept) and report.original_count == len(_all(sample[1]))
    assert report.lost_count == len(_all(sample[1])) - len(kept)
    last = max(t for _, t, _ in kept)
    assert f"(messages after log time {last / 1e9:.3f} s)" in report.describe()
    assert (bag / "bad_0.mcap.unfinished").exists() and _read(bag) == kept


def test_single_mcap_file(sample, tmp_path, capsys):
    bag = copy_bag(sample[0], tmp_path)
    path = bag / "bad_0.mcap"
    assert _run(capsys, "bag", "check", str(path))[0] == 0
    assert _run(capsys, "bag", "info", str(path))[0] == 0
    hit = sample[1][3]["index"]
    _flip(path, hit.chunk_start_offset + hit.chunk_length - 20)
    assert _run(capsys, "bag", "check", str(path))[0] == 1
    code, out, err = _run(capsys, "bag", "recover", str(path))  # used to be "not a bag directory"
    assert code == 0, err
    kept = _all([c for i, c in enumerate(sample[1]) if i != 3])
    assert _read(path) == kept and _read(bag) == kept  # the file, and the bag's rebuilt metadata.yaml
    loose = tmp_path / "loose.mcap"  # a file outside any bag directory: repaired, no metadata.yaml made
    shutil.copy(bag / "bad_0.mcap.damaged", loose)
    assert _run(capsys, "bag", "recover", str(loose))[0] == 0
    assert _read(loose) == kept and not (tmp_path / "metadata.yaml").exists()


def test_renamed_bag_directory(sample, tmp_path, capsys):
    moved = tmp_path / "moved"
    shutil.copytree(sample[0], moved)  # the directory renamed, its files keep the old names
    assert _read(moved) == _all(sample[1])
    assert _run(capsys, "bag", "check", str(moved))[0] == 0
    assert _run(capsys, "bag", "recover", str(moved))[0] == 0  # used to find no moved_<n>.mcap

    renamed = tmp_path / "renamed"  # the files renamed as well; metadata.yaml still names sample_0.mcap
    shutil.copytree(sample[0], renamed)
    (renamed / "sample_0.mcap").rename(renamed / "renamed_0.mcap")
    with BagReader(renamed) as reader:  # accepted: same split numbers, topics and counts checked
        assert reader.renamed == {"sample_0.mcap": "renamed_0.mcap"}
    assert _read(renamed) == _all(sample[1])
    code, out, _ = _run(capsys, "bag", "check", str(renamed))
    assert code == 1 and "metadata.yaml names sample_0.mcap, the directory holds renamed_0.mcap" in out
    assert _run(capsys, "bag", "recover", str(renamed))[0] == 0
    assert _run(capsys, "bag", "check", str(renamed))[0] == 0
    with Rosbag2Reader(renamed) as reader:  # rosbag2's layout again
        assert reader.message_count == len(_all(sample[1]))

    partial = tmp_path / "partial"
    shutil.copytree(sample[0], partial)
    info = yaml.safe_load((partial / "metadata.yaml").read_text())
    info["rosbag2_bagfile_information"]["relative_file_paths"].append("sample_1.mcap")
    (partial / "metadata.yaml").write_text(yaml.safe_dump(info))
    with pytest.raises(BagError, match=r"not valid rosbag2 metadata.*grstab bag recover"):
        BagReader(partial)


def test_missing_listed_file_names_what_the_directory_holds(sample, tmp_path):
    bag = copy_bag(sample[0], tmp_path, "two")
    shutil.copy(bag / "two_0.mcap", bag / "two_1.mcap")
    recover(bag)  # a two-file bag
    (bag / "two_1.mcap").rename(bag / "other_1.mcap")
    with pytest.raises(BagError, match=r"names two_1.mcap, which does not exist in the bag directory "
                                       r"\(it holds two_0.mcap\); `grstab bag recover"):
        BagReader(bag)


def test_empty_bag_plot_is_a_one_line_error(tmp_path, capsys):
    bag = tmp_path / "empty"
    with BagWriter(bag) as writer:
        for topic, (type_name, qos, _, _) in TOPICS.items():
            writer.add_topic(topic, type_name, offered_qos_profiles=qos)
    assert _run(capsys, "bag", "check", str(bag))[0] == 0
    code, out, _ = _run(capsys, "bag", "info", str(bag))
    assert code == 0 and "0 messages" in out
    png = tmp_path / "empty.png"
    args = argparse.Namespace(bag=str(bag), output=str(png), title="")
    with pytest.raises(BagError, match="has no message on its grstab topics") as err:  # used to draw empty axes
        plot.run(args)  # (the grstab command prints a ValueError as one line "grstab: ..." with exit code 2)
    assert "\n" not in str(err.value) and not png.exists()


def test_command_errors_are_one_line(tmp_path):
    (tmp_path / "text.mcap").write_text("not a bag\n")
    for argv in (["check", str(tmp_path / "nowhere")], ["recover", str(tmp_path / "text.mcap")],
                 ["info", str(tmp_path / "text.mcap")], ["check", str(tmp_path / "text.mcap")]):
        done = subprocess.run([sys.executable, "-m", "grstab.bag", *argv], capture_output=True, text=True,
                              timeout=120)
        assert done.returncode == 2 and done.stdout == "", argv
        assert done.stderr.count("\n") == 1 and done.stderr.startswith("grstab.bag: "), done.stderr


def test_player_says_a_non_bag_file_is_not_a_bag(tmp_path):
    (tmp_path / "notes.txt").write_text("hello\n" * 20)
    log = tmp_path / "player.log"
    proc = start_node("gr_monitor", "gr_player_node", isolated_ros_env(62), "-p", f"bag:={tmp_path / 'notes.txt'}",
                      log_path=log)
    assert proc.wait(60) == 1
    text = log.read_text()
    (line,) = [line for line in text.splitlines() if "[ERROR]" in line]
    assert "Traceback" not in text and "bag: " in line and "is not an MCAP file" in line
    assert "recover" not in line  # the old hint told to recover the file's parent directory


def test_the_sample_has_every_message_in_its_chunks(sample):
    """The ground truth the tests above index into: five or more chunks holding all 238 messages."""
    assert len(_all(sample[1])) == 238 and len(sample[1]) >= 5
    with BagReader(sample[0]) as reader:
        assert reader.message_count == 238 and reader.topics["/gr/rotor_state"].message_count == 200


def test_file_that_metadata_yaml_does_not_list_is_reported(sample, tmp_path, capsys):
    bag = copy_bag(sample[0], tmp_path, "extra")
    shutil.copy(bag / "extra_0.mcap", bag / "extra_1.mcap")  # e.g. a split file written after metadata.yaml
    code, out, _ = _run(capsys, "bag", "check", str(bag))
    assert code == 1 and "it holds extra_1.mcap, which metadata.yaml does not list" in out
    assert _run(capsys, "bag", "recover", str(bag))[0] == 0
    assert len(_read(bag)) == 2 * len(_all(sample[1]))


@pytest.fixture(scope="module")
def uncompressed(tmp_path_factory):
    bag = tmp_path_factory.mktemp("damage") / "plain"
    with BagWriter(bag, chunk_size=2048, compression="none") as writer:
        write_sample(writer)
    return bag, _chunks(bag / "plain_0.mcap")


@pytest.mark.parametrize("where", ["opcode", "records_length"])
def test_damaged_chunk_framing_costs_that_chunk_only(uncompressed, tmp_path, where):
    """Found by the fuzz test: a chunk opcode turned into a footer's stopped the scan; an uncompressed
    chunk whose records length lost one skipped the chunks after it."""
    bag = copy_bag(uncompressed[0], tmp_path)
    hit = uncompressed[1][1]["index"]
    position, bit = (hit.chunk_start_offset, 2) if where == "opcode" else (hit.chunk_start_offset + 9 + 32, 0)
    _flip(bag / "bad_0.mcap", position, bit)
    (report,) = recover(bag)
    assert report.lost_count == len(uncompressed[1][1]["messages"])
    assert _read(bag) == _all([c for i, c in enumerate(uncompressed[1]) if i != 1])


def test_damaged_profile_in_the_header_is_damage_not_a_foreign_file(sample, tmp_path):
    bag = copy_bag(sample[0], tmp_path)
    path = bag / "bad_0.mcap"
    _flip(path, path.read_bytes().index(b"ros2"), 0)  # 'ros2' -> 'sos2'; the data-section CRC fails
    with pytest.raises(BagError, match="profile 'sos2'"):
        BagReader(bag)
    (report,) = recover(bag)
    assert report.lost_count == 0 and _read(bag) == _all(sample[1])


def test_recovering_one_file_counts_its_losses_from_its_bag(sample, tmp_path):
    bag = copy_bag(sample[0], tmp_path)
    path = bag / "bad_0.mcap"
    path.write_bytes(path.read_bytes()[:sample[1][3]["index"].chunk_start_offset + 5])
    (report,) = recover(path)
    assert report.original_count == len(_all(sample[1])) and report.lost_count == len(_all(sample[1][3:]))


def test_a_bag_of_another_writer_checks_ok(tmp_path, capsys):
    """No false alarm on an MCAP bag written independently (rosbags' rosbag2 writer)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    string = store.types["std_msgs/msg/String"]
    with Writer(tmp_path / "other", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection("/chatter", string.__msgtype__, typestore=store)
        for i in range(300):
            writer.write(connection, 1000 + i, store.serialize_cdr(string(data=f"hello {i}" * 20), string.__msgtype__))
    code, out, _ = _run(capsys, "bag", "check", str(tmp_path / "other"))
    assert code == 0 and "300 messages" in out
    (report,) = recover(tmp_path / "other")
    assert not report.rewritten


def test_damage_of_unknown_times_is_placed_between_the_intact_chunks(sample, tmp_path):
    bag = copy_bag(sample[0], tmp_path)
    path = bag / "bad_0.mcap"
    chunks = [c["index"] for c in sample[1]]
    path.write_bytes(path.read_bytes()[:chunks[4].chunk_start_offset])  # killed: no summary to tell the times
    _flip(path, chunks[2].chunk_start_offset + 3, 7)  # and chunk 2's length broken: its own times unreadable
    (report,) = recover(bag)
    assert (f"lost log time between {chunks[1].message_end_time / 1e9:.3f} and "
            f"{chunks[3].message_start_time / 1e9:.3f} s") in report.describe()
    assert _read(bag) == _all([c for i, c in enumerate(sample[1]) if i in (0, 1, 3)])


@pytest.mark.parametrize("field", ["entry", "length"])
def test_damaged_message_index_loses_nothing_and_is_one_finding(sample, tmp_path, capsys, field):
    bag = copy_bag(sample[0], tmp_path)
    index = sample[1][2]["index"]
    at = min(index.message_index_offsets.values())  # the first message index record after chunk 2
    _flip(bag / "bad_0.mcap", at + 9 + 2 + 4 + 3 if field == "entry" else at + 9 + 2, 1)  # a timestamp, the length
    code, out, _ = _run(capsys, "bag", "check", str(bag))
    assert code == 1 and sum(line.startswith("  ") for line in out.splitlines()) == 1, out
    (report,) = recover(bag)
    assert report.lost_count == 0 and "lost log time" not in report.describe()
    assert _read(bag) == _all(sample[1])
