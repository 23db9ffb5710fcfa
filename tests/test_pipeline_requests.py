"""What the monitor's services ask of the pipeline, without ROS: a μ check on request
(MonitorPipeline.request_margin_check) and a reset of the identification after maintenance
(MonitorPipeline.reset_identification)."""
import dataclasses
import math

import numpy as np
import pytest

from grstab import diagnostics
from grstab.pipeline import EventReport, HealthReport, LceReport, MarginCheckUnavailable, MarginReport, MonitorPipeline
from test_pipeline import ROTOR, SMALL, FakeExecutor, fake_result, of, stream  # noqa: F401 (stream: a fixture)


def test_a_requested_check_starts_at_the_next_report_even_with_checks_off(stream):
    executor = FakeExecutor()
    pipe = MonitorPipeline(ROTOR, SMALL, margin_executor=executor)  # margin_period_s 0: no scheduled checks
    with pytest.raises(MarginCheckUnavailable, match="no rotor identified yet"):
        pipe.request_margin_check()
    pipe.ingest(stream.take(slice(0, 1500)))
    assert not executor.requests
    pipe.request_margin_check()
    assert not executor.requests  # not before the next report: the check runs on the rotor identified there
    pipe.ingest(stream.take(slice(1500, 1650)))
    assert len(executor.requests) == 1 and pipe.margin_reasons["request"] == 1 and pipe.margin_busy
    request = executor.requests[0]
    assert [name for name, _ in request.sets] == ["stiffness", "damping"] and request.reference is ROTOR
    with pytest.raises(MarginCheckUnavailable, match="a mu check is running"):
        pipe.request_margin_check()  # never two at once
    pipe.ingest(stream.take(slice(1650, 2500)))
    assert len(executor.requests) == 1  # one check per request
    executor.futures[0].set_result([fake_result(0.083), fake_result(0.7)])
    margins = of(pipe.poll(), MarginReport)
    assert [(m.uncertain, m.reason) for m in margins] == [("stiffness", "request"), ("damping", "request")]
    assert margins[0].stamp == pytest.approx(1.5, abs=1e-6)  # the first report after the request (every 0.1 s)
    assert "margin 8.3% (stiffness)" in pipe.statuses()[0].message


def test_a_requested_check_comes_before_the_scheduled_ones_and_restarts_the_period(stream):
    executor = FakeExecutor()
    pipe = MonitorPipeline(ROTOR, dataclasses.replace(SMALL, margin_period_s=2.0, margin_event_sigma=100.0),
                           margin_executor=executor)
    pipe.ingest(stream.take(slice(0, 1100)))
    assert pipe.margin_reasons["first"] == 1
    executor.futures[0].set_result([fake_result(0.2), fake_result(0.7)])
    pipe.ingest(stream.take(slice(1100, 1500)))
    pipe.request_margin_check()
    pipe.ingest(stream.take(slice(1500, 3400)))  # the period (2 s after the first check) would come due at 3.0 s
    assert pipe.margin_reasons["request"] == 1 and pipe.margin_reasons["period"] == 0
    executor.futures[1].set_result([fake_result(0.2), fake_result(0.7)])
    pipe.ingest(stream.take(slice(3400, 3700)))
    assert pipe.margin_reasons["period"] == 1 and len(executor.requests) == 3  # 2 s after the requested check (1.5 s)


def test_reset_identification_forgets_the_windows_and_the_margins_but_not_the_stream(stream):
    executor = FakeExecutor()
    pipe = MonitorPipeline(ROTOR, dataclasses.replace(SMALL, margin_period_s=1.0), margin_executor=executor)
    pipe.ingest(stream.take(slice(0, 2500)))  # the first check at 1 s (the one at 2 s skipped: it still runs)
    executor.futures[0].set_result([fake_result(0.03), fake_result(0.7)])
    pipe.ingest(stream.take(slice(2500, 3010)))  # the next at 3 s
    assert diagnostics.WARN == pipe.statuses()[0].level  # a low margin: what maintenance would fix
    assert pipe.identified.sample_count > 1500 and pipe.latest_lce is not None and pipe.latest_margins
    running = len(executor.requests)
    assert running == 2 and pipe.margin_busy  # a check around the old identification is running
    staged = stream.take(slice(3010, 3060))
    for i in range(len(staged)):  # staged, not processed yet: processed before the reset
        pipe.append(staged.stamps[i], staged.azimuth[i], staged.omega[i], staged.q[i, 2:], staged.qd[i, 2:],
                    staged.qdd[i, 2:], staged.q[i, :2], staged.qd[i, :2], staged.qdd[i, :2])
    accepted = pipe.accepted + len(staged)

    pipe.reset_identification(requested_by="maintenance")
    reports = pipe.poll()
    event, = of(reports, EventReport)
    assert (event.kind, event.detail) == ("identification_reset", "maintenance")
    assert event.stamp == pytest.approx(staged.stamps[-1]) == pipe.data_time
    assert pipe.accepted == accepted and pipe.identification_resets == 1
    assert pipe.identified.sample_count == 0  # the design rotor again
    np.testing.assert_array_equal(pipe.identified.rotor.lag_stiffness, ROTOR.lag_stiffness)
    np.testing.assert_array_equal(pipe.identified.rotor.lag_damping, ROTOR.lag_damping)
    assert pipe.latest_lce is None and not pipe.latest_margins and not pipe.forecasts and not pipe.margin_busy
    stability = pipe.statuses()[0]
    assert stability.level != diagnostics.WARN and dict(stability.values)["identification_resets"] == "1"
    with pytest.raises(MarginCheckUnavailable, match="no rotor identified yet"):
        pipe.request_margin_check()
    executor.futures[-1].set_result([fake_result(0.03), fake_result(0.7)])  # the old check comes back: discarded

    reports = pipe.ingest(stream.take(slice(3060, 3560)))
    assert not of(reports, MarginReport) and not pipe.latest_margins
    assert not [r for r in of(reports, EventReport) if r.kind in ("gap", "time_reset")]  # the stream went on
    assert pipe.gaps == 0 and pipe.time_resets == 0
    assert 0 < pipe.identified.sample_count <= 500 and pipe.identified.window_s < 0.5  # only data after the reset
    assert of(reports, HealthReport) and of(reports, LceReport)
    assert len(executor.requests) == running  # the schedule starts over: the first check 1 s after the reset
    pipe.ingest(stream.take(slice(3560, 4200)))  # the first report at 3.06 s after the reset, the check at 4.1 s
    assert len(executor.requests) == running + 1 and pipe.margin_reasons["first"] == 2


def test_reset_before_any_sample_and_a_pending_request_dropped(stream):
    executor = FakeExecutor()
    pipe = MonitorPipeline(ROTOR, SMALL, margin_executor=executor)
    pipe.reset_identification()
    event, = of(pipe.poll(), EventReport)
    assert event.kind == "identification_reset" and event.stamp == -math.inf
    pipe.ingest(stream.take(slice(0, 500)))
    pipe.request_margin_check()
    pipe.reset_identification()  # the request was for the identification just forgotten
    pipe.ingest(stream.take(slice(500, 1000)))
    assert not executor.requests and pipe.margin_reasons["request"] == 0
    assert np.isfinite(pipe.data_time)
