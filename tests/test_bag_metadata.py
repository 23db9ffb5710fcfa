"""metadata.yaml: the validator checks every key rosbag2's parser requires; writer output passes it
and loads in rosbags' rosbag2 reader; QoS profiles round-trip in both stored forms."""
import copy

import pytest
import yaml
from rosbags.rosbag2 import Reader as Rosbag2Reader
from rosbags.rosbag2 import ReaderError

from bag_samples import TOPICS, write_sample
from grstab.bag import BagWriter, QosProfile
from grstab.bag.metadata import validate
from grstab.bag.qos import INFINITE_NS, dump_profiles, parse_profiles

# The keys rosbag2_storage's YAML decoder (rosbag2_storage/yaml.hpp, Jazzy) reads from a version 9
# metadata.yaml, written down from that format independently of the validator's code.
INFO = "rosbag2_bagfile_information"
REQUIRED_V9 = [
    (INFO,), (INFO, "version"), (INFO, "storage_identifier"), (INFO, "duration"), (INFO, "duration", "nanoseconds"),
    (INFO, "starting_time"), (INFO, "starting_time", "nanoseconds_since_epoch"), (INFO, "message_count"),
    (INFO, "topics_with_message_count"), (INFO, "relative_file_paths"), (INFO, "compression_format"),
    (INFO, "compression_mode"), (INFO, "files"), (INFO, "custom_data"), (INFO, "ros_distro"),
    (INFO, "topics_with_message_count", 0, "message_count"), (INFO, "topics_with_message_count", 0, "topic_metadata"),
    *[(INFO, "topics_with_message_count", 0, "topic_metadata", k)
      for k in ("name", "type", "serialization_format", "offered_qos_profiles", "type_description_hash")],
    *[(INFO, "topics_with_message_count", 0, "topic_metadata", "offered_qos_profiles", 0, k)
      for k in ("history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
                "liveliness_lease_duration", "avoid_ros_namespace_conventions")],
    (INFO, "topics_with_message_count", 0, "topic_metadata", "offered_qos_profiles", 0, "deadline", "sec"),
    (INFO, "topics_with_message_count", 0, "topic_metadata", "offered_qos_profiles", 0, "lifespan", "nsec"),
    *[(INFO, "files", 0, k) for k in ("path", "starting_time", "duration", "message_count")],
    (INFO, "files", 0, "starting_time", "nanoseconds_since_epoch"), (INFO, "files", 0, "duration", "nanoseconds"),
]
# Of those, the ones rosbags' own rosbag2 reader also needs (a second, independent parser).
NEEDED_BY_ROSBAGS = {(INFO, "version"), (INFO, "storage_identifier"), (INFO, "relative_file_paths"),
                     (INFO, "topics_with_message_count"), (INFO, "duration"), (INFO, "starting_time"),
                     (INFO, "message_count"), (INFO, "topics_with_message_count", 0, "message_count"),
                     (INFO, "topics_with_message_count", 0, "topic_metadata"),
                     (INFO, "topics_with_message_count", 0, "topic_metadata", "name"),
                     (INFO, "topics_with_message_count", 0, "topic_metadata", "type"),
                     (INFO, "topics_with_message_count", 0, "topic_metadata", "serialization_format")}


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("meta") / "m"
    with BagWriter(path, max_file_duration_s=0.8, custom_data={"scenario": "nominal"}) as writer:
        write_sample(writer)
    return path


def _doc(bag):
    return yaml.safe_load((bag / "metadata.yaml").read_text())


def _delete(doc, key_path):
    node = doc
    for key in key_path[:-1]:
        node = node[key]
    del node[key_path[-1]]


def _path_text(key_path):
    return "".join(f"[{k}]" if isinstance(k, int) else (f".{k}" if i else k) for i, k in enumerate(key_path))


def test_writer_output_is_valid_and_rosbags_agrees(bag):
    doc = _doc(bag)
    assert validate(doc) == []
    info = doc[INFO]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap" and info["ros_distro"]
    assert info["custom_data"] == {"scenario": "nominal"}
    with Rosbag2Reader(bag) as reader:
        assert reader.message_count == info["message_count"]
        assert reader.start_time == info["starting_time"]["nanoseconds_since_epoch"]
        assert reader.duration == info["duration"]["nanoseconds"] + 1  # rosbags counts the end inclusively
        assert {c.topic: c.msgtype for c in reader.connections} == {t: v[0] for t, v in TOPICS.items()}
        assert all(c.digest.startswith("RIHS01_") for c in reader.connections)
        assert sum(1 for _ in reader.messages()) == info["message_count"]


@pytest.mark.parametrize("key_path", REQUIRED_V9, ids=_path_text)
def test_every_required_key_is_checked(bag, tmp_path, key_path):
    doc = _doc(bag)
    _delete(doc, key_path)
    problems = validate(doc)
    assert any(p.startswith(_path_text(key_path) + ": required key is missing") for p in problems), problems
    if key_path in NEEDED_BY_ROSBAGS:  # cross-check: rosbags' parser refuses the same file
        broken = tmp_path / "b"
        broken.mkdir()
        for f in bag.glob("*.mcap"):
            (broken / f.name).symlink_to(f)
        (broken / "metadata.yaml").write_text(yaml.safe_dump(doc))
        with pytest.raises((ReaderError, KeyError, TypeError)):
            with Rosbag2Reader(broken) as reader:
                list(reader.messages())


@pytest.mark.parametrize("edit, message", [
    (lambda i: i.update(message_count="12"), "message_count: must be an integer"),
    (lambda i: i.update(version=10), "version: 10 is not a rosbag2 metadata version"),
    (lambda i: i["duration"].update(nanoseconds=-1), "duration.nanoseconds: must be an integer >= 0"),
    (lambda i: i["topics_with_message_count"][0]["topic_metadata"].update(offered_qos_profiles="- depth: 1"),
     "offered_qos_profiles: must be a list"),
    (lambda i: i["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"][0].update(
        durability="sticky"), "QoS durability must be one of"),
    (lambda i: i.update(custom_data={"a": 1}), "custom_data: must be null or a mapping of strings"),
    (lambda i: i["files"][0].update(message_count=i["files"][0]["message_count"] + 1), "files: message counts add up"),
    (lambda i: i["relative_file_paths"].reverse(), "files: paths differ from relative_file_paths"),
    (lambda i: i["topics_with_message_count"].pop(), "counts add up to"),
])
def test_wrong_values_are_named(bag, edit, message):
    doc = _doc(bag)
    edit(doc[INFO])
    assert any(message in p for p in validate(doc)), validate(doc)


def test_older_versions_need_fewer_keys(bag):
    doc = _doc(bag)
    info = doc[INFO]
    v8 = copy.deepcopy(doc)
    v8[INFO]["version"] = 8
    for entry in v8[INFO]["topics_with_message_count"]:  # up to version 8 the QoS list is a YAML string
        meta = entry["topic_metadata"]
        meta["offered_qos_profiles"] = dump_profiles(parse_profiles(meta["offered_qos_profiles"]))
    assert validate(v8) == []
    v5 = copy.deepcopy(v8)
    v5[INFO]["version"] = 5
    for key in ("custom_data", "ros_distro"):
        del v5[INFO][key]
    for entry in v5[INFO]["topics_with_message_count"]:
        del entry["topic_metadata"]["type_description_hash"]
    assert validate(v5) == [] and info["version"] == 9


def test_qos_profiles_round_trip_and_old_forms():
    profiles = (QosProfile(), QosProfile(history="keep_all", depth=0, reliability="best_effort",
                                         durability="transient_local", deadline_ns=1_500_000_000))
    assert parse_profiles(dump_profiles(profiles)) == profiles
    assert parse_profiles([p.to_dict() for p in profiles]) == profiles
    legacy = {"history": 1, "depth": 5, "reliability": 2, "durability": 1, "deadline": {"sec": 2147483647,
              "nsec": 4294967295}, "lifespan": {"sec": 0, "nsec": 0}, "liveliness": 1,
              "liveliness_lease_duration": {"sec": 9223372036, "nsec": 854775807},
              "avoid_ros_namespace_conventions": False}
    (old,) = parse_profiles([legacy])
    assert (old.history, old.reliability, old.durability) == ("keep_last", "best_effort", "transient_local")
    assert old.deadline_ns == INFINITE_NS and old.lifespan_ns == 0 and old.liveliness_lease_duration_ns == INFINITE_NS
    assert parse_profiles("") == () and parse_profiles("[]") == ()
    with pytest.raises(ValueError, match="lacks the key 'depth'"):
        parse_profiles([{k: v for k, v in legacy.items() if k != "depth"}])
    with pytest.raises(ValueError, match="not valid YAML"):
        parse_profiles("- [")
