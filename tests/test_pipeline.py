"""The monitor pipeline without ROS: input validation, gaps, time resets, LCE, margin scheduling."""
import concurrent.futures
import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from grstab import diagnostics
from grstab.excitation import ExcitationSettings
from grstab.floquet import floquet_exponents, monodromy
from grstab.ingest import SampleStage
from grstab.pipeline import (PARAMETERS, CheckedMargin, EventReport, HealthReport, LceReport, MarginReport,
                             MonitorConfig, MonitorPipeline, SampleBatch)
from grstab.presets import sanches2013
from grstab.simulate import RotorSimulator

ROTOR = sanches2013()
SMALL = MonitorConfig(window_s=3.0, id_window_s=2.0, lce_convergence_tol=0.03, margin_period_s=0.0)


@pytest.fixture(scope="module")
def stream():
    """8 s of the nominal rotor, excited, with light measurement noise."""
    sim = RotorSimulator(ROTOR, 1e-3, excitation=ExcitationSettings(force_std=2000.0),
                         noise_std={"lag_acceleration": 1e-2, "lag_rate": 1e-4}, seed=7)
    s = sim.step(8000)
    return SampleBatch.from_measured(s.time, s.azimuth, s.omega, s.measured)


def of(reports, kind):
    return [r for r in reports if isinstance(r, kind)]


def with_values(batch, index, **fields):
    """A copy of ``batch`` with the given fields overwritten at ``index``."""
    arrays = {f.name: getattr(batch, f.name).copy() for f in dataclasses.fields(batch) if getattr(batch, f.name) is not None}
    for name, value in fields.items():
        arrays[name][index] = value
    return SampleBatch(**arrays)


def append_all(pipe, batch, lag_angle=None):
    reports = []
    n = ROTOR.n_dof
    for i in range(len(batch)):
        due = pipe.append(batch.stamps[i], batch.azimuth[i], batch.omega[i],
                          batch.q[i, 2:] if lag_angle is None or i not in lag_angle else lag_angle[i],
                          batch.qd[i, 2:], batch.qdd[i, 2:], batch.q[i, :2], batch.qd[i, :2], batch.qdd[i, :2])
        if due:
            reports += pipe.process()
    assert n == 6
    return reports + pipe.process()


def test_sample_stage_fills_to_capacity_and_drains_in_order(stream):
    stage = SampleStage(ROTOR.n_dof, capacity=100)
    assert stage.drain() is None and stage.newest_stamp() == -math.inf
    part = stream.take(slice(0, 130))
    assert stage.put_batch(part, 10) == 110 and stage.full  # 100 of the 120 offered fit
    drained = stage.drain()
    assert len(stage) == 0 and not stage.full
    np.testing.assert_array_equal(drained.stamps, part.stamps[10:110])
    np.testing.assert_array_equal(drained.qdd, part.qdd[10:110])
    stage.put(stamp=part.stamps[120], azimuth=part.azimuth[120], omega=part.omega[120],
              hub_displacement=part.q[120, :2], lag_angle=part.q[120, 2:], hub_velocity=part.qd[120, :2],
              lag_rate=part.qd[120, 2:], hub_acceleration=part.qdd[120, :2], lag_acceleration=part.qdd[120, 2:])
    assert stage.newest_stamp() == part.stamps[120]
    again = stage.drain()
    np.testing.assert_array_equal(again.q, part.q[120:121])
    kept = drained.stamps.copy()
    assert stage.put_batch(stream.take(slice(200, 300))) == 100
    np.testing.assert_array_equal(drained.stamps, kept)  # a drained batch is a copy: the buffer is reused


def level(pipe, name):
    return next(s for s in pipe.statuses() if s.name == name).level


def test_clean_stream_reports_on_the_data_time_grid(stream):
    pipe = MonitorPipeline(ROTOR, SMALL)
    reports = pipe.ingest(stream)
    assert pipe.accepted == len(stream) and sum(pipe.rejected.values()) == 0 and pipe.gaps == 0
    health = of(reports, HealthReport)
    stamps = np.array([r.stamp for r in health])
    # the first sample, then the first sample at or after each 0.1 s
    assert stamps[0] == 0.0 and np.allclose(np.diff(stamps), 0.1, atol=1.5e-3)
    lce = of(reports, LceReport)
    assert lce[-1].estimate.converged and lce[-1].estimate.window_s == pytest.approx(3.0, abs=0.01)
    assert level(pipe, diagnostics.INPUT) == diagnostics.OK


def extend_all(pipe, batch, sizes):
    """The node's path: staged in pieces of the given sizes (cycled), processed when due."""
    reports, lo, k = [], 0, 0
    while lo < len(batch):
        hi = min(len(batch), lo + sizes[k % len(sizes)])
        if pipe.extend(batch.take(slice(lo, hi))):
            reports += pipe.process()
        lo, k = hi, k + 1
    return reports + pipe.process()


@pytest.mark.parametrize("path", ["append", "extend"])
def test_staged_paths_equal_batch_path(stream, path):
    """append per sample (a deserialised message) and extend per piece (a bulk-decoded wake-up of
    the node, pieces of 1 to 5000 samples: across report times and the stage's capacity) give the
    reports of one ingest of the whole stream."""
    part = stream.take(slice(0, 6000))
    batch = MonitorPipeline(ROTOR, SMALL).ingest(part)
    staged = (append_all(MonitorPipeline(ROTOR, SMALL), part) if path == "append"
              else extend_all(MonitorPipeline(ROTOR, SMALL), part, [1, 37, 250, 5000, 8]))
    assert [type(r) for r in batch] == [type(r) for r in staged]
    for a, b in zip(of(batch, LceReport), of(staged, LceReport)):
        assert a.stamp == b.stamp
        np.testing.assert_allclose(a.estimate.exponents, b.estimate.exponents, rtol=1e-12)
    assert [r.stamp for r in of(batch, HealthReport)] == [r.stamp for r in of(staged, HealthReport)]


def test_lce_matches_floquet_exponents():
    """Nominal sanches2013 at 10 pi: the largest window LCE is the largest real part of the Floquet
    exponents. (The lower ones of a 10 s window scatter by several 0.01 1/s: the 4-fold
    degenerate pair at -0.47 is not resolved by pair averaging; the largest settles once the
    window starts after the basis has aligned, about 8 s.)"""
    sim = RotorSimulator(ROTOR, 1e-3, excitation=ExcitationSettings(force_std=2000.0), seed=11)
    s = sim.step(22000)
    pipe = MonitorPipeline(ROTOR, MonitorConfig(margin_period_s=0.0, lce_decimation=1))
    est = of(pipe.ingest(SampleBatch.from_measured(s.time, s.azimuth, s.omega, s.measured)), LceReport)[-1].estimate
    omega = ROTOR.omega_nominal
    reference = np.max(floquet_exponents(monodromy(ROTOR, omega), 2 * np.pi / omega).real)
    assert est.converged and est.regime == "stable"
    assert est.exponents[0] == pytest.approx(reference, abs=0.003)


@pytest.mark.parametrize("field, value, reason", [
    ("omega", np.nan, "not_finite"), ("stamps", np.inf, "not_finite"), ("qdd", np.nan, "not_finite"),
    ("q", 1e9, "outlier"), ("qd", 1e3, "outlier"), ("q", 1e101, "implausible"), ("omega", 0.0, "omega_out_of_range"),
    ("omega", 500.0, "omega_out_of_range"),
])
def test_bad_samples_rejected_by_reason_and_recovery(stream, field, value, reason):
    bad = np.arange(1000, 1020)
    batch = with_values(stream.take(slice(0, 6000)), bad, **{field: value})
    pipe = MonitorPipeline(ROTOR, dataclasses.replace(SMALL, thresholds=diagnostics.Thresholds(input_hold_s=2.0)))
    pipe.ingest(batch.take(slice(0, 1500)))
    assert pipe.rejected[reason] == 20 and sum(pipe.rejected.values()) == 20
    assert level(pipe, diagnostics.INPUT) == diagnostics.WARN
    assert reason in next(s for s in pipe.statuses() if s.name == diagnostics.INPUT).message
    reports = pipe.ingest(batch.take(slice(1500, 6000)))
    assert pipe.accepted == 6000 - 20
    assert level(pipe, diagnostics.INPUT) == diagnostics.OK  # 4.5 s of good data > input_hold_s
    assert of(reports, LceReport)[-1].estimate.converged


def test_wrong_array_lengths_rejected(stream):
    part = stream.take(slice(0, 4000))
    pipe = MonitorPipeline(ROTOR, SMALL)
    reports = append_all(pipe, part, lag_angle={i: part.q[i, 2:5] for i in range(100, 110)})
    assert pipe.rejected["wrong_length"] == 10 and pipe.accepted == 3990
    assert of(reports, LceReport)[-1].estimate.sample_count == pipe.config.window_steps  # the window is full


def test_two_second_gap_restarts_the_lce_window(stream):
    keep = (stream.stamps < 2.5) | (stream.stamps >= 4.5)
    pipe = MonitorPipeline(ROTOR, dataclasses.replace(SMALL, id_window_s=4.0))
    reports = pipe.ingest(stream.take(keep))
    gaps = of(reports, EventReport)
    assert len(gaps) == 1 and gaps[0].kind == "gap" and gaps[0].value == pytest.approx(2.001, abs=1e-6)
    assert pipe.gaps == 1 and pipe.last_gap_s == pytest.approx(2.001, abs=1e-6)
    assert sum(pipe.rejected.values()) == 0
    lce = of(reports, LceReport)
    just_after = [r for r in lce if 4.5 < r.stamp < 5.0]
    assert just_after and all(r.estimate.sample_count < 260 and not r.estimate.converged for r in just_after)
    assert lce[-1].estimate.converged  # refilled by t = 7.5 s
    # the identification keeps data from both sides of the gap: at 5 s its window spans it
    health = next(r.result for r in of(reports, HealthReport) if r.stamp >= 5.0)
    assert health.window_s > 3.8 and health.sample_count > 1500


def test_single_backwards_stamp_dropped(stream):
    batch = with_values(stream.take(slice(0, 3000)), 1500, stamps=1.2)
    pipe = MonitorPipeline(ROTOR, SMALL)
    pipe.ingest(batch)
    assert pipe.rejected["stamp_not_increasing"] == 1 and pipe.time_resets == 0 and pipe.accepted == 2999
    dup = with_values(stream.take(slice(3000, 3010)), 0, stamps=stream.stamps[2999])
    pipe.ingest(dup)
    assert pipe.rejected["stamp_not_increasing"] == 2


def test_time_jumping_back_for_good_is_a_time_reset(stream):
    """The stream restarts 4 s earlier (a restarted simulator): after reset_after_samples
    rejected samples the pipeline follows the new time line."""
    first, again = stream.take(slice(0, 6000)), stream.take(slice(2000, 8000))
    restarted = SampleBatch.concat(first, again)
    pipe = MonitorPipeline(ROTOR, dataclasses.replace(SMALL, reset_after_samples=50))
    reports = pipe.ingest(restarted)
    assert pipe.time_resets == 1 and pipe.rejected["stamp_not_increasing"] == 49
    event = next(r for r in reports if isinstance(r, EventReport))
    assert event.kind == "time_reset" and event.value == pytest.approx(first.stamps[-1] - again.stamps[49])
    lce = of(reports, LceReport)
    assert lce[-1].stamp == pytest.approx(again.stamps[-1], abs=0.1)
    assert lce[-1].estimate.sample_count == pipe.config.window_steps
    assert of(reports, HealthReport)[-1].result.window_s <= 2.0 + 0.11  # only data of the new time line


class FakeExecutor:
    """Records margin requests; futures complete when the test says so."""

    def __init__(self):
        self.requests, self.futures = [], []

    def submit(self, fn, request):
        self.requests.append(request)
        self.futures.append(concurrent.futures.Future())
        return self.futures[-1]


def fake_result(value, multiplier=0.98):
    return CheckedMargin(SimpleNamespace(margin=value, floquet_max_multiplier_nominal=multiplier, seconds=1.5))


def test_margin_checks_first_then_every_period_never_two_at_once(stream):
    executor = FakeExecutor()
    pipe = MonitorPipeline(ROTOR, dataclasses.replace(SMALL, margin_period_s=1.0, margin_event_sigma=100.0),
                           margin_executor=executor)
    pipe.ingest(stream.take(slice(0, 990)))
    assert len(executor.requests) == 0  # the first check after half the identification window (1 s)
    pipe.ingest(stream.take(slice(990, 1100)))
    assert len(executor.requests) == 1 and pipe.margin_reasons["first"] == 1
    request = executor.requests[0]
    assert [name for name, _ in request.sets] == ["stiffness", "damping"]
    assert request.sets[0][1] == (0, 1, 2, 3) and request.n_h == 30 and request.method == "foh"
    assert request.omega == pytest.approx(ROTOR.omega_nominal)
    pipe.ingest(stream.take(slice(1100, 3050)))  # two more periods pass while the check runs
    assert len(executor.requests) == 1 and pipe.margin_skipped == 2 and pipe.margin_busy
    executor.futures[0].set_result([fake_result(0.083), fake_result(0.7)])
    reports = pipe.poll()
    margins = of(reports, MarginReport)
    assert [m.uncertain for m in margins] == ["stiffness", "damping"]
    assert margins[0].stamp == pytest.approx(1.0, abs=1e-3)  # the data the nominal came from
    assert margins[0].nominal_stiffness_deviation.shape == (4,)
    assert margins[0].time_to_instability_s == math.inf  # no boundary plane: no forecast
    pipe.ingest(stream.take(slice(3050, 4100)))
    assert len(executor.requests) == 2 and pipe.margin_reasons["period"] == 1
    executor.futures[1].set_exception(RuntimeError("mu failed"))
    pipe.poll()
    assert pipe.margin_failures == 1 and "mu failed" in pipe.last_margin_error
    stability = pipe.statuses()[0]
    assert dict(stability.values)["margin_failures"] == "1"
    assert "margin 8.3% (stiffness)" in stability.message  # the last good result stays


def test_margin_levels_reach_the_stability_status(stream):
    executor = FakeExecutor()
    pipe = MonitorPipeline(ROTOR, dataclasses.replace(SMALL, margin_period_s=1.0), margin_executor=executor)
    pipe.ingest(stream.take(slice(0, 2500)))
    executor.futures[0].set_result([fake_result(0.03), fake_result(0.7)])
    pipe.poll()
    assert level(pipe, diagnostics.STABILITY) == diagnostics.WARN
    pipe.ingest(stream.take(slice(2500, 3500)))
    executor.futures[1].set_result([fake_result(0.01), fake_result(0.7)])
    pipe.poll()
    assert level(pipe, diagnostics.STABILITY) == diagnostics.ERROR


def test_margin_sets_skip_zero_nominals():
    from grstab.presets import hammond1974
    pipe = MonitorPipeline(hammond1974().with_damper("saturated", cl_ratio=0.0), SMALL)
    assert pipe.margin_sets(pipe.rotor) == ()
    pipe = MonitorPipeline(hammond1974(), SMALL)
    assert pipe.margin_sets(pipe.rotor) == (("damping", (0, 1, 2, 3)),)


@pytest.mark.parametrize("values, field", [
    ({"window_s": 0.1}, "window_s"), ({"n_h": 2.5}, "n_h"), ({"discretization": "euler"}, "discretization"),
    ({"margin_warn": 0.01, "margin_error": 0.02}, "margin_error"), ({"omega_min_fraction": 3.0}, "omega_min_fraction"),
    ({"lce_rate_hz": math.nan}, "lce_rate_hz"), ({"bogus": 1}, "bogus"),
])
def test_invalid_config_named(values, field):
    with pytest.raises(ValueError, match=field):
        MonitorConfig.from_parameters(values)


def test_config_round_trip_and_read_only():
    config = MonitorConfig.from_parameters({"margin_warn": 0.06, "n_h": 40})
    assert config.thresholds.margin_warn == 0.06 and config.n_h == 40
    assert MonitorConfig.from_parameters(config.parameters()) == config
    assert {s.name for s in PARAMETERS} == set(config.parameters())
    pipe = MonitorPipeline(ROTOR, config)
    pipe.reconfigure(dataclasses.replace(config, n_h=20, reset_after_samples=50,
                                         thresholds=dataclasses.replace(config.thresholds, lce_error=0.2)))
    assert pipe.config.n_h == 20
    # run-time settings reach every part that uses them, not only the config
    assert pipe.growth.min_rate == 0.2 and pipe.validator.outliers.accept_after == 50
    with pytest.raises(ValueError, match="window_s: read-only"):
        pipe.reconfigure(dataclasses.replace(config, window_s=5.0))
    with pytest.raises(ValueError, match="lce_exponents"):
        MonitorPipeline(ROTOR, MonitorConfig(lce_exponents=13))


def test_energy_coordinates_steady_a_short_window():
    """lce_coordinates: the same 3 s window over the same 25 s stream, in raw SI and in energy
    coordinates: both centre on the Floquet exponent (-0.091 1/s); the energy coordinates spread
    far less once settled (the finite-window fluctuation of a non-normal system)."""
    sim = RotorSimulator(ROTOR, 1e-3, excitation=ExcitationSettings(force_std=200.0),
                         noise_std={"lag_angle": 1e-5, "lag_rate": 1e-4, "lag_acceleration": 1e-2}, seed=3)
    s = sim.step(25000)
    batch = SampleBatch.from_measured(s.time, s.azimuth, s.omega, s.measured)
    settled = {}
    for coordinates in ("si", "energy"):
        pipe = MonitorPipeline(ROTOR, MonitorConfig(window_s=3.0, margin_period_s=0.0, lce_coordinates=coordinates))
        reports = [r for r in pipe.ingest(batch) if isinstance(r, LceReport) and r.stamp > 15.0]
        settled[coordinates] = np.array([r.estimate.exponents[0] for r in reports])
    for values in settled.values():
        assert np.median(values) == pytest.approx(-0.091, abs=0.01)
    assert np.std(settled["energy"]) < 0.005 < 0.02 < np.std(settled["si"])
    with pytest.raises(ValueError, match="lce_coordinates"):
        MonitorConfig.from_parameters({**MonitorConfig().parameters(), "lce_coordinates": "polar"})


def test_a_failing_change_test_is_reported_and_monitoring_goes_on(stream):
    """A numerical failure of the change detector (as the singular 2SLS solve the typical-sensor
    limit-cycle run found) is an event with the error, not an exception out of ingest: the LCE and
    the identification go on."""
    pipe = MonitorPipeline(ROTOR, SMALL)

    def failing(sums):
        raise np.linalg.LinAlgError("Singular matrix")

    pipe.detector.test = failing
    reports = pipe.ingest(stream)
    failures = [r for r in of(reports, EventReport) if r.kind == "change_detection_failure"]
    assert failures and failures[0].detail == "Singular matrix"
    assert of(reports, LceReport) and of(reports, HealthReport)[-1].result.sample_count > 0
