"""Early-warning mechanisms of the monitor pipeline on short streams (no ROS).

References are independent of the monitor: the simulator's aging profiles (truth), the accurate
Floquet multiplier of the true aged rotor (onset, growth rate), and the μ margin of the true rotor.
"""
import dataclasses
import math

import numpy as np
import pytest

from grstab import diagnostics, floquet
from grstab.aging import Constant, Drift, Step, blade_deviations
from grstab.pipeline import EventReport, MarginReport, MonitorConfig, MonitorPipeline, SampleBatch
from grstab.presets import sanches2013
from grstab.simulate import DEFAULT_EXCITATION, DEFAULT_INITIAL_LAG_RAD, DEFAULT_NOISE_STD, RotorSimulator

ROTOR = sanches2013()
NONE = (Constant(0.0),) * 4


def stream(seconds, stiffness=NONE, damping=NONE, seed=5):
    state0 = np.zeros(ROTOR.n_states)
    state0[2] = DEFAULT_INITIAL_LAG_RAD
    sim = RotorSimulator(ROTOR, 1e-3, stiffness_aging=stiffness, damping_aging=damping, excitation=DEFAULT_EXCITATION,
                         noise_std=DEFAULT_NOISE_STD, seed=seed, initial_state=state0)
    s = sim.step(int(round(seconds * 1000)))
    return SampleBatch.from_measured(s.time, s.azimuth, s.omega, s.measured)


def feed(pipe, batch, every_s=1.0):
    """Ingest in pieces; the stability status after each (data time, status)."""
    out, step = [], int(round(every_s * 1000))
    for lo in range(0, len(batch), step):
        pipe.ingest(batch.take(slice(lo, lo + step)))
        out.append((pipe.data_time, pipe.statuses()))
    return out


def max_multiplier(dk, dc):
    return float(floquet.max_multiplier(floquet.monodromy(ROTOR.aged(dk, dc), ROTOR.omega_nominal)))


def onset(stiffness, damping, t_end):
    lo, hi = 0.0, t_end
    while hi - lo > 0.01:
        mid = 0.5 * (lo + hi)
        unstable = max_multiplier(blade_deviations(stiffness, mid), blade_deviations(damping, mid)) >= 1.0
        lo, hi = (lo, mid) if unstable else (mid, hi)
    return hi


def test_a_lost_damper_is_detected_and_the_window_restarts_at_the_step():
    """Blade 2's damper fails at 4.1 s: the change is found within a second, located at a block
    boundary next to the step, and the restarted window reads dC = -1 from (almost only)
    post-change data (a 10 s window mean would read about -0.1 a second after the step)."""
    damping = (Constant(0.0), Step(time=4.1, deviation=-1.0), Constant(0.0), Constant(0.0))
    pipe = MonitorPipeline(ROTOR, MonitorConfig(margin_period_s=0.0))
    reports = pipe.ingest(stream(5.5, damping=damping))
    changes = [r for r in reports if isinstance(r, EventReport) and r.kind == "change"]
    assert len(changes) == 1 and changes[0].detail == "blade 2"
    assert abs(changes[0].value - 4.1) <= 0.25, changes[0].value  # located to the block boundary (0.25 s)
    assert changes[0].stamp - 4.1 <= 1.0  # found within a second of data
    assert pipe.identified.damping_deviation[1] == pytest.approx(-1.0, abs=0.1)
    blade = next(s for s in pipe.statuses() if s.name == diagnostics.blade_status_name(1))
    assert blade.level == diagnostics.ERROR and "damper lost" in blade.message


def test_no_change_detected_on_nominal_data():
    pipe = MonitorPipeline(ROTOR, MonitorConfig(margin_period_s=0.0))
    reports = pipe.ingest(stream(30.0, seed=8))
    assert not [r for r in reports if isinstance(r, EventReport) and r.kind == "change"]
    assert pipe.rejected["outlier"] == 0


def test_a_change_triggers_a_margin_check_without_waiting_for_the_period():
    damping = (Constant(0.0), Constant(0.0), Step(time=4.1, deviation=-1.0), Constant(0.0))
    pipe = MonitorPipeline(ROTOR, MonitorConfig(margin_period_s=60.0))
    reports = pipe.ingest(stream(6.0, damping=damping))
    margins = [r for r in reports if isinstance(r, MarginReport)]
    reasons = [m.reason for m in margins if m.uncertain == "damping"]
    assert reasons[0] == "first" and "change" in reasons and "period" not in reasons, reasons
    after = [m for m in margins if m.reason == "change"]
    assert after[0].stamp - 4.1 <= 1.0
    # the rotor with one damper gone is unstable (accurate Floquet of the true rotor): ERROR, naming blade 3
    assert max_multiplier(0.0, [0, 0, -1.0, 0]) > 1.0
    assert after[0].result.floquet_max_multiplier_nominal > 1.0 and after[0].time_to_instability_s == 0.0
    stability = pipe.statuses()[0]
    assert stability.level == diagnostics.ERROR and "(worst blade 3)" in stability.message


def test_forecast_on_a_linear_drift_is_within_its_uncertainty():
    """All four stiffnesses drift +0.4 %/s from 2 s: at the defaults the live forecast of the time
    to instability must cover the true remaining time (accurate Floquet onset of the true rotor)
    within 3 sigma plus the 1 s the levels are read at. (Checks run synchronously here: a test
    must not depend on the machine's load; bench/detection.py models their latency.)"""
    stiffness = (Drift(rate=0.004, start=2.0),) * 4
    true_onset = onset(stiffness, NONE, 40.0)
    assert 22.0 < true_onset < 25.0  # +8.3 % at 0.4 %/s
    pipe = MonitorPipeline(ROTOR, MonitorConfig())
    checked = 0
    for t, statuses in feed(pipe, stream(20.0, stiffness=stiffness)):
        values = dict(statuses[0].values)
        remaining, std = float(values["time_to_instability_s"]), float(values["time_to_instability_std_s"])
        if t < 12.0 or not math.isfinite(remaining):
            continue
        checked += 1
        assert abs(remaining - (true_onset - t)) <= 3.0 * std + 1.0, (t, remaining, std, true_onset - t)
    assert checked >= 6
    assert statuses[0].level >= diagnostics.WARN and "margin gone in" in statuses[0].message


def test_margin_to_first_order_follows_the_true_margin_between_checks():
    """No check after the first (a 60 s period, events off): the first-order margin carried along
    a symmetric drift equals the μ margin of the true rotor (the boundary is flat there)."""
    from grstab.margin import mu_margin

    stiffness = (Drift(rate=0.004, start=3.0),) * 4
    config = MonitorConfig(margin_period_s=60.0, margin_event_sigma=100.0, margin_min_spacing_s=60.0)
    pipe = MonitorPipeline(ROTOR, config)
    pipe.ingest(stream(14.0, stiffness=stiffness))
    assert pipe.margin_checks == 1
    truth = blade_deviations(stiffness, pipe.data_time)
    true_margin = mu_margin(ROTOR.aged(truth, 0.0), ROTOR.omega_nominal, uncertain="stiffness").margin
    assert pipe.forecasts["stiffness"].margin == pytest.approx(true_margin, abs=0.005)


def test_diverging_motion_read_by_a_monitor_that_starts_late():
    """Blade 1's damper is gone (unstable rotor); the monitor sees only 8 s of data from 30 s on,
    scaled by 1e6 (far beyond any fixed plausibility limit of the old monitor): no sample is
    rejected, and the level is ERROR with the measured growth near the Floquet exponent."""
    damping = (Step(time=0.0, deviation=-1.0), Constant(0.0), Constant(0.0), Constant(0.0))
    batch = stream(38.0, damping=damping)
    late = batch.take(slice(30000, None))
    late = dataclasses.replace(late, q=late.q * 1e6, qd=late.qd * 1e6, qdd=late.qdd * 1e6)
    pipe = MonitorPipeline(ROTOR, MonitorConfig(margin_period_s=0.0))
    statuses = feed(pipe, late)[-1][1]
    assert sum(pipe.rejected.values()) == 0 and pipe.accepted == len(late)
    stability = statuses[0]
    exponent = math.log(max_multiplier(0.0, [-1.0, 0, 0, 0])) * ROTOR.omega_nominal / (2 * math.pi)  # ~ +0.10 1/s
    assert stability.level == diagnostics.ERROR and "diverging" in stability.message
    assert float(dict(stability.values)["growth_rate_1_s"]) == pytest.approx(exponent, rel=0.3)


def test_nominal_motion_is_not_diverging():
    pipe = MonitorPipeline(ROTOR, MonitorConfig(margin_period_s=0.0))
    for _, statuses in feed(pipe, stream(25.0, seed=9))[5:]:
        assert "diverging" not in statuses[0].message


def test_an_isolated_spike_costs_one_sample_not_the_estimates():
    """One lag sample at 5e5 rad (issue: hardening): rejected as an outlier, no blade alarm."""
    batch = stream(8.0, seed=4)
    q = batch.q.copy()
    q[6000, 3] = 5e5
    pipe = MonitorPipeline(ROTOR, MonitorConfig(margin_period_s=0.0, window_s=3.0))
    pipe.ingest(dataclasses.replace(batch, q=q))
    assert pipe.rejected["outlier"] == 1 and pipe.accepted == len(batch) - 1
    assert all(s.level == diagnostics.OK for s in pipe.statuses()[1:5])


class FailingExecutor:
    """Every margin check fails (a μ worker that keeps timing out)."""

    def submit(self, fn, request):
        import concurrent.futures
        future = concurrent.futures.Future()
        future.set_exception(TimeoutError("mu check timed out"))
        return future


def test_stale_margin_does_not_hold_the_level_at_ok():
    """The first check succeeds, every later one fails: once the margin is older than
    margin_max_age_s the stability status says so (WARN), instead of staying OK."""
    config = MonitorConfig.from_parameters({"margin_period_s": 2.0, "margin_max_age_s": 5.0, "window_s": 3.0})
    pipe = MonitorPipeline(ROTOR, config)
    batch = stream(12.0, seed=6)
    pipe.ingest(batch.take(slice(0, 1500)))  # the first check (after 2 s) has not run yet: nothing to age
    pipe.ingest(batch.take(slice(1500, 2500)))
    assert pipe.margin_checks == 1 and pipe.statuses()[0].level == diagnostics.OK
    pipe.executor = FailingExecutor()
    pipe.ingest(batch.take(slice(2500, None)))
    stability = pipe.statuses()[0]
    assert pipe.margin_failures >= 3
    assert stability.level == diagnostics.WARN and "margin checks failing" in stability.message


def test_small_angle_validity_bounds():
    """The simulator's warning when its motion leaves the linearised model (once, in gr_sim_node)."""
    from grstab.simulate import SMALL_ANGLE_LAG_RAD, small_angle_excess

    states = np.zeros((3, ROTOR.n_states))
    assert small_angle_excess(4, states) is None
    states[1, 4] = -1.5 * SMALL_ANGLE_LAG_RAD  # blade 3
    assert "lag angle reached 0.15 rad" in small_angle_excess(4, states)
    states[1, 4], states[2, 0] = 0.0, 0.2
    assert "hub moved 0.2 m" in small_angle_excess(4, states)
    states[2, 0], states[2, 6] = 0.0, 5.0  # a lag rate is no angle
    assert small_angle_excess(4, states) is None


def test_an_isolated_future_stamp_costs_one_sample():
    """One sample stamped 2 s ahead (issue: hardening): dropped as a stamp jump, no gap, no
    rejected stream, no time reset; also when it is the last sample of a batch."""
    batch = stream(6.0, seed=4)
    for split in (None, 3001):  # inside a batch; at the end of one (held for the next)
        stamps = batch.stamps.copy()
        stamps[3000] += 2.0
        bad = dataclasses.replace(batch, stamps=stamps)
        pipe = MonitorPipeline(ROTOR, MonitorConfig(margin_period_s=0.0, window_s=3.0))
        if split is None:
            pipe.ingest(bad)
        else:
            pipe.ingest(bad.take(slice(0, split)))
            pipe.ingest(bad.take(slice(split, None)))
        assert pipe.rejected["stamp_jump"] == 1 and sum(pipe.rejected.values()) == 1, pipe.rejected
        assert pipe.gaps == 0 and pipe.time_resets == 0 and pipe.accepted == len(batch) - 1


def test_a_real_gap_is_still_a_gap():
    batch = stream(6.0, seed=4)
    later = batch.take(slice(3000, None))
    gapped = SampleBatch.concat(batch.take(slice(0, 3000)), dataclasses.replace(later, stamps=later.stamps + 2.0))
    pipe = MonitorPipeline(ROTOR, MonitorConfig(margin_period_s=0.0, window_s=3.0))
    pipe.ingest(gapped)
    assert pipe.gaps == 1 and sum(pipe.rejected.values()) == 0 and pipe.accepted == len(batch)


@pytest.mark.parametrize("field, value, reason", [
    ("stamps", float(2**31 - 1), "bad_stamp"), ("stamps", -1.0, "bad_stamp"),
    ("azimuth", 7.0, "azimuth_out_of_range"), ("azimuth", -0.1, "azimuth_out_of_range"),
])
def test_invalid_stamps_and_azimuths_are_rejected_by_name(field, value, reason):
    batch = stream(2.0, seed=4)
    arrays = {name: getattr(batch, name).copy() for name in ("stamps", "azimuth")}
    arrays[field][1000] = value
    pipe = MonitorPipeline(ROTOR, MonitorConfig(margin_period_s=0.0, window_s=1.0, id_window_s=1.0))
    pipe.ingest(dataclasses.replace(batch, **arrays))
    assert pipe.rejected[reason] == 1 and sum(pipe.rejected.values()) == 1


def test_stamp_with_nanoseconds_past_a_second_is_invalid():
    from grstab.outputs import stamp_seconds

    assert stamp_seconds(12, 500_000_000) == 12.5
    assert stamp_seconds(12, 4_000_000_000) == -1.0 and stamp_seconds(12, -1) == -1.0


def test_data_time_executor_delays_by_cpu_time_not_by_a_loaded_machine():
    """The benchmark's model of the node's μ worker (a core of its own): a job that waits (as one
    starved by other processes would) costs no data time; one that computes costs its CPU time."""
    import time

    from grstab.scheduling import DataTimeExecutor

    now = [100.0]
    executor = DataTimeExecutor(lambda: now[0], time_scale=2.0)
    waited = executor.submit(time.sleep, 0.3)
    now[0] += 0.02
    assert waited.done()  # 0.3 s of wall time, ~0 of CPU

    def compute(seconds):
        end = time.process_time() + seconds
        while time.process_time() < end:
            pass
        return "done"

    computed = executor.submit(compute, 0.2)
    assert not computed.done()  # due 0.4 s of data later (0.2 s of CPU at twice real time)
    now[0] += 0.38
    assert not computed.done()
    now[0] += 0.2
    assert computed.done() and computed.result() == "done"
