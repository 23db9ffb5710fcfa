"""The TypeScript stack Foxglove uses (tools/ts-verify) reads every .mcap through its summary index and
decodes every message from the stored schema, with the same counts and values as rosbags."""
import pytest

from bag_samples import TOPICS, as_plain, rosbags_read, ts_verify, write_sample
from grstab.bag import BagWriter


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_ts_stack_agrees_with_rosbags(tmp_path, compression):
    bag = tmp_path / "ts"
    with BagWriter(bag, compression=compression, chunk_size=4096, max_file_duration_s=0.75) as writer:
        write_sample(writer)
    report = ts_verify(bag)
    seen = rosbags_read(bag)
    assert len(report["files"]) == len(list(bag.glob("*.mcap"))) >= 2
    for entry in report["files"]:
        assert entry["profile"] == "ros2" and entry["chunks"] > 0 and entry["metadata"] == ["rosbag2"]
        assert set(entry["topics"]) == set(TOPICS)
        assert all(t["encoding"] == "cdr" and t["schema_encoding"] == "ros2msg" and t["qos"] and t["type_hash"]
                   for t in entry["topics"].values())
    assert {t: v["count"] for t, v in report["topics"].items()} == {t: v["count"] for t, v in seen.items()}
    assert report["message_count"] == sum(v["count"] for v in seen.values())
    for topic, info in report["topics"].items():
        assert info["type"] == seen[topic]["type"]
        assert info["last"] == as_plain(seen[topic]["messages"][-1]), topic


def test_ts_stack_rejects_a_file_without_summary(tmp_path):
    bag = tmp_path / "cut"
    with BagWriter(bag) as writer:
        write_sample(writer, duration_s=0.5)
    path = bag / "cut_0.mcap"
    path.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(AssertionError, match="ts-verify: .*cut_0.mcap"):
        ts_verify(path)
