"""End-to-end monitoring scenarios over real DDS (issue: the monitor node).

Each test runs one scenario of ``tools/scenario.py``: simulator, monitor and recorder as separate
processes found through the ament index, on an own ROS_DOMAIN_ID with localhost-only discovery,
the simulator in sim time at 2x real time. The bag the recorder wrote is then read back and the
monitor's outputs are checked against independent references: the offline μ margin and the
accurate Floquet exponents of the true rotor (``/gr/sim/truth``, which the monitor never reads).

Alarm times are judged in data time (``first_*_data_s``: the newest sample behind the level):
publication times add the monitor's backlog, which depends on how busy the machine is. Both are
printed (``pytest -s``) with the lead time before the true onset.
"""
import json
import math
import pathlib
import sys

import numpy as np
import pytest

from grstab import diagnostics, floquet, presets
from grstab.margin import mu_margin
from grstab.report import read_series, summarize

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tools"))
import scenario  # noqa: E402  (tools/scenario.py)

pytestmark = [pytest.mark.dds, pytest.mark.slow]

# Domain ids of this file: 89, 94-100 (see ros_helpers.py for the other areas; Linux allows 0-101).
DOMAINS = {"nominal": 94, "stiffness_drift": 95, "damper_failure": 96, "limit_cycle": 97,
           "saturated_stable": 98, "damping_drift": 99}


def run(name, tmp_path):
    """(series, summary) of one scenario run; the summary is printed for the record."""
    bag = scenario.run(name, tmp_path / name, domain_id=DOMAINS[name], quiet=True)
    series = read_series(bag)
    summary = summarize(series)
    print(f"\n[{name}] " + json.dumps({k: v for k, v in summary.items() if not isinstance(v, dict)}))
    return series, summary


def converged_largest(series, after_s=0.0):
    keep = series.lce_converged & (series.lce_t >= after_s)
    return series.lce_largest[keep]


def levels(series, name):
    t, level, message = series.status[name]
    return t, level, message


def largest_floquet_exponent(rotor, omega):
    return math.log(floquet.max_multiplier(floquet.monodromy(rotor, omega))) * omega / (2 * math.pi)


def test_nominal_is_ok_with_the_offline_margin_and_the_floquet_exponent(tmp_path):
    series, summary = run("nominal", tmp_path)
    rotor = presets.sanches2013()
    assert summary["rotor_state_samples"] == 25000  # lossless: every sample of 25 s at 1 kHz
    assert summary["final_stability_level"] == "OK" and summary["first_warn_s"] is None
    for uncertain in ("stiffness", "damping"):
        offline = mu_margin(rotor, rotor.omega_nominal, uncertain=uncertain).margin
        m = series.margin[uncertain]
        assert m["t"].size >= 2 and np.all(m["confirmed"])
        # identified nominal ~ true nominal; within 10 %: a check can take a spurious deviation of a few
        # tenths of a per cent (the lag-compensated estimate is noisier than the window mean)
        np.testing.assert_allclose(m["margin"], offline, rtol=0.1)
    # abs 0.01 on the last check: a spurious deviation of a few tenths of a per cent, which the noisier
    # lag-compensated identification sometimes applies on nominal data, moves it by up to 0.6 %
    assert offline == pytest.approx(0.198, abs=0.005) and series.margin["stiffness"]["margin"][-1] == \
        pytest.approx(0.085, abs=0.01)
    reference = largest_floquet_exponent(rotor, rotor.omega_nominal)  # -0.091 1/s
    lce = converged_largest(series, after_s=12.0)
    assert lce.size >= 20
    assert np.median(lce) == pytest.approx(reference, abs=0.02)


def test_stiffness_drift_warns_then_errors_before_the_true_onset(tmp_path):
    """The demo, with the monitor at its defaults (no per-scenario tuning)."""
    series, summary = run("stiffness_drift", tmp_path)
    onset = summary["true_onset_s"]
    assert onset is not None and 55.0 < onset < 66.0  # +8.3 % at +0.15 %/s from 5 s
    margin = series.margin["stiffness"]["margin"]
    assert margin.size >= 8 and margin[0] == pytest.approx(0.085, abs=0.005)
    assert np.all(np.diff(margin) <= 0.005)  # falls monotonically, within the identification noise
    warn, error = summary["first_warn_data_s"], summary["first_error_data_s"]
    assert warn is not None and error is not None
    assert warn < error < onset, (warn, error, onset)
    assert onset - warn >= 10.0, (warn, onset)
    forecast = summary.get("forecast")  # (a slow drift's rate may stay below forecast_sigma: no forecast)
    if forecast:  # the first finite forecast covers the true remaining time
        assert abs(forecast["time_to_instability_s"] - forecast["true_remaining_s"]) <= \
            3.0 * forecast["time_to_instability_std_s"] + 2.0, forecast
    print(f"[stiffness_drift] lead time before the true onset (data time): WARN {onset - warn:.1f} s, "
          f"ERROR {onset - error:.1f} s; publication: WARN {summary.get('lead_time_warn_s')} s, "
          f"ERROR {summary.get('lead_time_error_s')} s")
    # the identified aging follows the truth (lag-compensated: the trend's value at the newest sample)
    final = np.array(summary["identified_final"]["stiffness_deviation"])
    truth = np.array(summary["truth_final"]["stiffness_deviation"])
    assert np.all(np.abs(final - truth) < 0.01), (final, truth)


def test_damping_drift_warns_early(tmp_path):
    """All four dampers -0.5 %/s from 5 s, the monitor at its defaults: WARN at least 10 s and ERROR
    before the true onset (the damper estimates are ten times noisier than the stiffness ones; the
    rates of the longer identification window make the forecast and the lag compensation work on
    them too)."""
    series, summary = run("damping_drift", tmp_path)
    onset = summary["true_onset_s"]
    assert onset is not None and 40.0 < onset < 48.0  # -19.8 % at -0.5 %/s from 5 s
    warn, error = summary["first_warn_data_s"], summary["first_error_data_s"]
    assert error is not None and error < onset, (warn, error, onset)
    warn = error if warn is None else min(warn, error)  # the level may go straight to ERROR
    assert onset - warn >= 10.0, (warn, onset)
    print(f"[damping_drift] lead time before the true onset (data time): WARN {onset - warn:.1f} s, "
          f"ERROR {onset - error:.1f} s")


def test_damper_failure_names_the_blade_and_the_margin_sees_the_dissimilar_rotor(tmp_path):
    """Blade 3's damper is lost at 10 s, the monitor at its defaults: ERROR naming blade 3 within
    2 s of data, plus the diagnostics period (1 s of wall time: 2 s of data at 2x real time)."""
    series, summary = run("damper_failure", tmp_path)
    error = summary["first_error_data_s"]
    assert error is not None and 10.0 <= error <= 14.0, error
    t, level, message = levels(series, diagnostics.STABILITY)
    first_error = next(m for m, lvl in zip(series.stability_messages, level) if lvl == diagnostics.ERROR)
    assert "(worst blade 3)" in first_error, first_error
    dc = np.array(summary["identified_final"]["damping_deviation"])
    std = np.array(summary["identified_final"]["damping_deviation_std"])
    assert dc[2] == pytest.approx(-1.0, abs=0.05) and np.all(np.abs(dc[[0, 1, 3]]) < 0.05), dc
    assert np.all(std < 0.05)
    t, level, message = levels(series, "gr_monitor: blade 3")
    assert level[-1] >= diagnostics.WARN and "damper lost" in message
    for other in (1, 2, 4):
        assert levels(series, f"gr_monitor: blade {other}")[1][-1] == diagnostics.OK
    # the rotor with blade 3's damper gone is itself unstable (true multiplier > 1): ERROR
    assert summary["true_max_multiplier_final"] > 1.0
    assert summary["final_stability_level"] == "ERROR"
    # LCE responds: from the nominal -0.09 1/s to the failed rotor's positive Floquet exponent
    # once the window (10 s) holds only data after the failure
    failed = presets.sanches2013().aged(damping_deviation=[0.0, 0.0, -1.0, 0.0])
    reference = largest_floquet_exponent(failed, failed.omega_nominal)  # +0.10 1/s
    after = series.lce_largest[series.lce_t > 25.0]
    assert after.size >= 50 and np.median(after) == pytest.approx(reference, abs=0.03)
    # the margin checks after the failure analysed the dissimilar rotor (nominal multiplier > 1)
    damping = series.margin["damping"]
    late = damping["t"] >= 12.0
    assert np.all(damping["nominal_multiplier"][late] > 1.0) and np.all(damping["margin"][late] == 0.0)
    assert np.all(damping["nominal_multiplier"][damping["t"] <= 10.0] < 1.0)


def test_saturated_small_cl_is_a_limit_cycle_warn(tmp_path):
    series, summary = run("limit_cycle", tmp_path)
    lce = converged_largest(series, after_s=20.0)
    assert lce.size >= 20 and np.median(np.abs(lce)) < 0.02  # largest LCE ~ 0
    t, level, message = levels(series, diagnostics.STABILITY)
    late = (t >= 30.0) & (level != diagnostics.STALE)  # the statuses after the input stopped are STALE
    assert late.sum() >= 5 and np.all(level[late] == diagnostics.WARN), message
    assert summary["final_stability_level"] == "WARN" and "limit cycle" in summary["final_stability_message"]
    amplitude = np.rad2deg(np.abs(series.lag_angle[series.state_t > 30.0]).max())
    assert 0.005 < amplitude < 0.03  # a bounded cycle of about 0.015 deg (Tamer and Masarati)


def test_saturated_cl_equal_cd_is_ok(tmp_path):
    series, summary = run("saturated_stable", tmp_path)
    assert summary["final_stability_level"] == "OK"
    lce = converged_largest(series, after_s=15.0)
    # at rest the Jacobian is the linear rotor (slope C_L = C_d); the lag-rate noise in the
    # measured state adds 2 chi |v| to the damper slope there, about -0.05 1/s on the exponent
    reference = largest_floquet_exponent(presets.hammond1974(), presets.hammond1974().omega_nominal)  # -1.06
    assert lce.size >= 10 and np.median(lce) == pytest.approx(reference, abs=0.08)
    assert np.median(lce) < reference


def test_the_runner_watches_progress_not_wall_time():
    """The runner declares a run hung only when neither the sim time (/clock) nor the monitor's data
    stamp advances: a run slowed down by back-pressure on a loaded machine is not a failure."""
    import time

    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from grstab import outputs
    from grstab.ros import topics
    from ros_helpers import DdsPeer, wait_until

    watch = scenario.ProgressWatch(89)
    peer = DdsPeer(89, "progress_source")
    try:
        clock = topics.publisher(peer.node, outputs.CLOCK)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        diagnostics_pub = peer.node.create_publisher(DiagnosticArray, "/gr/monitor/diagnostics", latched)
        peer.start()
        time.sleep(1.0)
        watch.spin(0.1)
        assert watch.stalled_s() >= 1.0 and watch.sim_time_s < 0  # nothing published: no progress

        def advanced_to(sim_time_s):
            clock.publish(Clock(clock=Time(sec=int(sim_time_s), nanosec=int(sim_time_s % 1 * 1e9))))
            watch.spin(0.1)
            return watch.sim_time_s == sim_time_s
        assert wait_until(lambda: advanced_to(2.5), 20.0)
        assert watch.stalled_s() < 0.5
        status = DiagnosticStatus(name="/gr_monitor: stability", values=[
            KeyValue(key="data_stamp_s", value="70.0"), KeyValue(key="margin_busy", value="True")])
        diagnostics_pub.publish(DiagnosticArray(status=[status]))
        assert wait_until(lambda: watch.spin(0.1) or watch.monitor["data_stamp_s"] == "70.0", 20.0)
        assert not watch.monitor_done(70.0)  # a μ check still running
        status.values[1].value = "False"
        diagnostics_pub.publish(DiagnosticArray(status=[status]))
        assert wait_until(lambda: watch.spin(0.1) or watch.monitor_done(70.0), 20.0)
        assert not watch.monitor_done(80.0)
    finally:
        peer.close()
        watch.close()
