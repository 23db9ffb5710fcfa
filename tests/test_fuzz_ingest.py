"""Property-based fuzzing of the monitor's ingest (issue: hardening): random RotorState contents
through :meth:`grstab.pipeline.MonitorPipeline.append`, and random serialized (some damaged)
messages through :func:`grstab.rotor_state_input.stage_serialized`, the node's path.

Invariants: no exception escapes; every sample is counted once (accepted, rejected by one reason,
or held back as a possible stamp jump); nothing non-finite, out of range or badly stamped is
accepted; the statuses can always be computed.
"""
import math

import bag_samples
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from grstab.bag import message_definition
from grstab.outputs import stamp_seconds
from grstab.pipeline import MAX_STAMP_S, MonitorConfig, MonitorPipeline
from grstab.presets import sanches2013
from grstab.rotor_state_input import stage_serialized

ROTOR = sanches2013()
CONFIG = MonitorConfig(margin_period_s=0.0, window_s=1.0, id_window_s=1.0)

value = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e-2, 1e-2),
                  st.sampled_from([0.0, 1e6, -1e6, 1e101, 5e5]))
lengths = st.sampled_from([4, 4, 4, 4, 0, 3, 5])
sample = st.fixed_dictionaries({
    "sec": st.one_of(st.integers(0, 5), st.sampled_from([2**31 - 1, -1])),
    "nanosec": st.one_of(st.integers(0, 999_999_999), st.sampled_from([1_000_000_000, 4_000_000_000])),
    "azimuth": st.one_of(st.floats(0.0, 6.28), value),
    "omega": st.one_of(st.just(ROTOR.omega_nominal), value),
    "lag": st.tuples(lengths, value), "hub": st.tuples(st.sampled_from([2, 2, 2, 1, 3]), value),
})


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(sample, min_size=1, max_size=60), st.randoms(use_true_random=False))
def test_random_rotor_states_are_counted_and_never_crash(samples, rng):
    pipe = MonitorPipeline(ROTOR, CONFIG)
    good = 0
    for i, s in enumerate(samples):
        n_lag, lag_value = s["lag"]
        n_hub, hub_value = s["hub"]
        lag = [lag_value if rng.random() < 0.2 else 1e-3 * rng.random() for _ in range(n_lag)]
        hub = [hub_value if rng.random() < 0.2 else 1e-4 * rng.random() for _ in range(n_hub)]
        stamp = stamp_seconds(s["sec"], s["nanosec"])
        if pipe.append(stamp, s["azimuth"], s["omega"], lag, lag, lag, hub, hub, hub):
            pipe.process()
        values = [stamp, s["azimuth"], s["omega"], *lag, *hub]
        good += (n_lag == 4 and n_hub == 2 and all(math.isfinite(v) and abs(v) <= 1e100 for v in values)
                 and 0.0 <= stamp < MAX_STAMP_S and 0.0 <= s["azimuth"] < 2 * math.pi
                 and 0.2 * ROTOR.omega_nominal <= s["omega"] <= 2.0 * ROTOR.omega_nominal)
    pipe.process()
    assert pipe.accepted + sum(pipe.rejected.values()) + pipe.held == len(samples)
    assert pipe.accepted <= good  # nothing that fails a check is accepted
    statuses = pipe.statuses()
    assert statuses[0].name.endswith("stability") and all(0 <= s.level <= 3 for s in statuses)
    assert np.all(np.isfinite(pipe.identified.stiffness_deviation))


# --- the node's path: serialized messages (grstab.rotor_state_input) ---------------------------

ROTOR_STATE_TYPE = "gr_stability_msgs/msg/RotorState"
damage = st.one_of(st.just(None), st.just(None), st.tuples(st.just("truncate"), st.floats(0.0, 1.0)),
                   st.tuples(st.just("append"), st.binary(min_size=1, max_size=9)),
                   st.tuples(st.just("flip"), st.floats(0.0, 1.0), st.integers(1, 255)),
                   st.tuples(st.just("replace"), st.binary(max_size=40)))


def damaged(data: bytes, how, frame_end: int) -> bytes:
    """``data`` truncated, extended, with one byte flipped after the frame_id string (a flip inside
    it can make invalid UTF-8, which only the per-message decoder refuses), or replaced."""
    if how is None:
        return data
    if how[0] == "truncate":
        return data[:int(how[1] * (len(data) - 1))]
    if how[0] == "append":
        return data + how[1]
    if how[0] == "flip":
        i = frame_end + int(how[1] * (len(data) - frame_end - 1))
        return data[:i] + bytes([data[i] ^ how[2]]) + data[i + 1:]
    return how[1]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(sample, st.sampled_from(["rotor_hub", "rotor_hub", "", "hub_frame_2"]), damage),
                min_size=1, max_size=60), st.randoms(use_true_random=False))
def test_serialized_rotor_states_counted_as_one_by_one(messages, rng):
    """Random messages, serialized (a few frame_ids: several layouts), some damaged, through
    :func:`stage_serialized` (bulk decoding where the layout allows) in random wake-up batches:
    every message counted once, and the counters equal those of decoding and appending each one
    on its own (the path before bulk decoding), with the undecodable ones counted as such."""
    definition = message_definition(ROTOR_STATE_TYPE)
    encode = bag_samples.encoder(ROTOR_STATE_TYPE)
    decode = DecoderFactory().decoder_for("cdr", Schema(id=1, name=ROTOR_STATE_TYPE, encoding="ros2msg", data=definition.text.encode()))
    serialized = []
    for s, frame, how in messages:
        n_lag, lag_value = s["lag"]
        n_hub, hub_value = s["hub"]
        lag = [lag_value if rng.random() < 0.2 else 1e-3 * rng.random() for _ in range(n_lag)]
        hub = [hub_value if rng.random() < 0.2 else 1e-4 * rng.random() for _ in range(n_hub)]
        sec = min(max(s["sec"], -2**31), 2**31 - 1)
        data = encode({"header": {"stamp": {"sec": sec, "nanosec": s["nanosec"] % 2**32}, "frame_id": frame},
                       "azimuth": s["azimuth"], "omega": s["omega"], "lag_angle": lag, "lag_rate": lag,
                       "lag_acceleration": lag, "hub_displacement": hub, "hub_velocity": hub, "hub_acceleration": hub})
        serialized.append(damaged(data, how, 4 + 12 + len(frame) + 1))
    bulk, one_by_one = MonitorPipeline(ROTOR, CONFIG), MonitorPipeline(ROTOR, CONFIG)
    lo = 0
    while lo < len(serialized):
        hi = lo + rng.randint(1, 25)
        if stage_serialized(bulk, serialized[lo:hi], decode).due:
            bulk.process()
        lo = hi
    bulk.process()
    undecodable = 0
    for data in serialized:
        try:
            msg = decode(data)
        except Exception:  # noqa: BLE001 - as the node: any decoder error
            undecodable += 1
            continue
        if one_by_one.append(stamp_seconds(msg.header.stamp.sec, msg.header.stamp.nanosec), msg.azimuth, msg.omega,
                             msg.lag_angle, msg.lag_rate, msg.lag_acceleration, msg.hub_displacement,
                             msg.hub_velocity, msg.hub_acceleration):
            one_by_one.process()
    one_by_one.process()
    assert bulk.accepted + sum(bulk.rejected.values()) + bulk.held == len(serialized)
    assert bulk.rejected["undecodable"] == undecodable
    assert (bulk.accepted, bulk.held) == (one_by_one.accepted, one_by_one.held)
    assert {k: v for k, v in bulk.rejected.items() if k != "undecodable"} == \
        {k: v for k, v in one_by_one.rejected.items() if k != "undecodable"}
