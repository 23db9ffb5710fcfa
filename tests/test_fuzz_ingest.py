"""Property-based fuzzing of the monitor's ingest (issue: hardening): random RotorState contents
through :meth:`grstab.pipeline.MonitorPipeline.append`, the node's path.

Invariants: no exception escapes; every sample is counted once (accepted, rejected by one reason,
or held back as a possible stamp jump); nothing non-finite, out of range or badly stamped is
accepted; the statuses can always be computed.
"""
import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from grstab.outputs import stamp_seconds
from grstab.pipeline import MAX_STAMP_S, MonitorConfig, MonitorPipeline
from grstab.presets import sanches2013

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
