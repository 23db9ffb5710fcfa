"""The bulk RotorState CDR decoder (grstab.bag.rotor_state_cdr) against mcap_ros2's dynamic decoder."""
from __future__ import annotations

import pathlib

import numpy as np
import pytest

from bag_samples import ROTOR_STATE, encoder, rotor_state
from grstab.bag import BagReader
from grstab.bag.rotor_state_cdr import RotorStateLayout, decode_rotor_states

ROOT = pathlib.Path(__file__).resolve().parents[1]
FIELDS = ("lag_angle", "lag_rate", "lag_acceleration", "hub_displacement", "hub_velocity", "hub_acceleration")


def assert_equal_to_decoded(arrays, row: int, msg) -> None:
    assert arrays.sec[row] == msg.header.stamp.sec and arrays.nanosec[row] == msg.header.stamp.nanosec
    assert arrays.frame_id == msg.header.frame_id
    assert arrays.azimuth[row] == msg.azimuth and arrays.omega[row] == msg.omega
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(arrays, name)[row], np.asarray(getattr(msg, name), dtype=float))


def test_every_message_of_a_sample_bag_equals_the_dynamic_decoder():
    with BagReader(ROOT / "bags" / "nominal") as reader:
        items = list(reader.messages("/gr/rotor_state"))
    arrays, index = decode_rotor_states([item.data for item in items])
    assert (index == np.arange(len(items))).all()  # one layout in the whole recording
    for k, item in enumerate(items):
        assert_equal_to_decoded(arrays, k, item.message)
    layout = RotorStateLayout.of(items[0].data)
    assert layout.encode(arrays) == [item.data for item in items]  # and back, byte for byte


@pytest.mark.parametrize("blades, frame", [(4, "rotor_hub"), (3, ""), (7, "a_longer_frame_name"), (0, "x")])
def test_layouts_equal_the_dynamic_codec(blades, frame):
    encode = encoder(ROTOR_STATE)
    fields = [rotor_state(i, blades) for i in range(5)]
    for f in fields:
        f["header"]["frame_id"] = frame
    datas = [encode(f) for f in fields]
    arrays, index = decode_rotor_states(datas)
    assert (index == np.arange(5)).all()
    layout = RotorStateLayout.of(datas[0])
    assert layout.size == len(datas[0]) and layout.encode(arrays) == datas
    for k, f in enumerate(fields):
        assert arrays.sec[k] == f["header"]["stamp"]["sec"] and arrays.azimuth[k] == f["azimuth"]
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(arrays, name)[k], f[name])


def test_other_layouts_are_left_to_the_dynamic_decoder():
    encode = encoder(ROTOR_STATE)
    datas = [encode(rotor_state(i)) for i in range(6)]
    datas[1] = encode(rotor_state(1, blades=3))  # another blade count
    datas[2] = datas[2][:-3]  # truncated
    datas[3] = b"\x00\x00\x00\x00" + datas[3][4:]  # big-endian encapsulation: not decoded in bulk
    arrays, index = decode_rotor_states(datas)
    assert index.tolist() == [0, -1, -1, -1, 1, 2]
    assert arrays.lag_angle.shape == (3, 4)
    assert decode_rotor_states([b"", b"\x00\x01\x00\x00"])[0] is None


def test_every_truncation_is_left_to_the_dynamic_decoder():
    """A message cut at any byte (found by tests/test_fuzz_ingest.py: a cut inside the alignment
    before the first sequence count made the layout probe read past the end) is never decoded in
    bulk, and nothing raises."""
    data = encoder(ROTOR_STATE)(rotor_state(0))
    for cut in range(len(data)):
        assert RotorStateLayout.of(data[:cut]) is None, cut
        assert decode_rotor_states([data[:cut], data])[1].tolist() == [-1, 0]


def test_the_rotors_blade_count_decides_the_layout():
    """A stray message of another blade count at the head of a batch does not send the rest of the
    batch to the dynamic decoder when the rotor's blade count is given."""
    encode = encoder(ROTOR_STATE)
    datas = [encode(rotor_state(0, blades=3))] + [encode(rotor_state(i)) for i in range(1, 4)]
    assert decode_rotor_states(datas)[1].tolist() == [0, -1, -1, -1]  # the first layout found
    arrays, index = decode_rotor_states(datas, n_blades=4)
    assert index.tolist() == [-1, 0, 1, 2] and arrays.lag_angle.shape == (3, 4)
