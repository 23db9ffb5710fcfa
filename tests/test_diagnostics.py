"""Level logic of the monitor's diagnostics (pure, no ROS)."""
import math
from types import SimpleNamespace

from grstab.divergence import Growth
from grstab.forecast import MarginForecast
from grstab.pipeline import MarginView

import numpy as np
import pytest

from grstab.diagnostics import (ERROR, OK, STALE, WARN, BladeWarnHold, Thresholds, blade_status_name, blade_statuses,
                                combine, input_status, stability_status, worst_blade)

TH = Thresholds()


def lce(largest, converged=True, regime=None):
    regime = regime or ("stable" if largest < -0.01 else "limit_cycle" if largest <= 0.01 else "unstable")
    return SimpleNamespace(exponents=np.array([largest, largest, -0.4, -0.4]), converged=converged,
                           regime=regime if converged else "unknown", sample_count=5000, window_s=10.0)


def margin(value, multiplier=0.98, forecast=None, age_s=0.0):
    return MarginView(value, multiplier, forecast, age_s)


def falling(margin_now, seconds, std=1.0):
    """A forecast that puts the margin at 0 in ``seconds``."""
    return MarginForecast("stiffness", margin_now, 0.001, -margin_now / seconds, 1e-4, seconds, std,
                          max(margin_now - 0.02, 0.0) / (margin_now / seconds))


@pytest.mark.parametrize("seconds, level", [(200.0, OK), (20.0, WARN), (3.0, ERROR)])
def test_forecast_levels(seconds, level):
    status = stability_status(lce(-0.09), {"stiffness": margin(0.08, forecast=falling(0.08, seconds))}, 0.0, TH,
                              worst_blade=2)
    assert status.level == level, status.message
    values = dict(status.values)
    assert float(values["time_to_instability_s"]) == pytest.approx(seconds)
    if level != OK:
        assert f"margin gone in {seconds:.1f}" in status.message and "(worst blade 2)" in status.message


def test_no_forecast_reads_inf():
    values = dict(stability_status(lce(-0.09), {"stiffness": margin(0.08)}, 0.0, TH).values)
    assert values["time_to_instability_s"] == "inf" and values["time_to_error_s"] == "inf"


def test_old_margin_warns_that_checks_fail():
    status = stability_status(lce(-0.09), {"stiffness": margin(0.08, age_s=45.0)}, 0.0, TH)
    assert status.level == WARN and "margin checks failing" in status.message and "45 s old" in status.message


def test_first_order_margin_past_zero_is_an_error():
    status = stability_status(lce(-0.09), {"stiffness": margin(-0.01)}, 0.0, TH)
    assert status.level == ERROR and "margin gone" in status.message


def test_diverging_motion_is_an_error_even_before_any_estimate():
    growth = Growth(rate=0.1, rate_std=0.001, r2=0.999, span_s=4.75, diverging=True)
    status = stability_status(None, {}, 0.0, TH, growth=growth)
    assert status.level == ERROR and "diverging" in status.message and "+0.1 1/s" in status.message


@pytest.mark.parametrize("margins, level", [
    ({"stiffness": margin(0.6), "damping": margin(0.2)}, OK),  # both model checks contradict: no finding
    ({}, WARN),  # no margin yet: only the LCE contradicts
    ({"stiffness": margin(0.6), "damping": margin(0.04)}, WARN),  # a low margin: the growth may be real
    ({"stiffness": margin(0.6, age_s=45.0)}, WARN),  # an old margin does not contradict
])
def test_growth_against_a_stable_lce_is_a_finding_unless_the_margins_also_contradict(margins, level):
    growth = Growth(rate=0.1, rate_std=0.001, r2=0.999, span_s=7.75, diverging=True)
    status = stability_status(lce(-0.09), margins, 0.0, TH, growth=growth)
    assert status.level == level
    assert ("grows at +0.1 1/s" in status.message) == (level == WARN), status.message
    assert dict(status.values)["growth_rate_1_s"] == "0.1"


@pytest.mark.parametrize("estimate, margins, level, words", [
    (lce(-0.09), {"stiffness": margin(0.6), "damping": margin(0.083)}, OK, "stable: largest LCE -0.09 1/s, margin 8.3% (damping)"),
    (lce(-0.09), {"stiffness": margin(0.04)}, WARN, "stiffness margin 4.0%"),
    (lce(-0.09), {"stiffness": margin(0.01)}, ERROR, "stiffness margin 1.0%"),
    (lce(-0.09), {"stiffness": margin(0.3, multiplier=1.001)}, ERROR, "identified rotor unstable"),
    (lce(-0.03), {"stiffness": margin(0.083)}, WARN, "approaching 0"),
    (lce(0.002), {}, WARN, "limit cycle"),
    (lce(0.2), {"stiffness": margin(0.083)}, ERROR, "unstable"),
    (lce(0.2, converged=False), {"stiffness": margin(0.083)}, OK, "not converged"),
    (lce(-0.09), {}, OK, "no margin yet"),
    (lce(-0.09, converged=False), {}, STALE, "warming up"),
    (None, {}, STALE, "warming up"),
])
def test_stability_levels(estimate, margins, level, words):
    status = stability_status(estimate, margins, 0.0, TH)
    assert status.level == level, status.message
    assert words in status.message
    assert status.name == "gr_monitor: stability"


def test_error_wins_over_warn_and_message_keeps_the_worst_finding():
    status = stability_status(lce(0.2), {"stiffness": margin(0.04)}, 0.0, TH)
    assert status.level == ERROR and "unstable" in status.message and "margin" not in status.message


def test_stale_when_input_stopped():
    status = stability_status(lce(-0.09), {"stiffness": margin(0.083)}, 5.0, TH)
    assert status.level == STALE and "5.0 s" in status.message


def test_thresholds_are_applied_not_hard_coded():
    th = Thresholds(margin_warn=0.1, margin_error=0.09, lce_warn=0.1)
    assert stability_status(lce(-0.2), {"stiffness": margin(0.095)}, 0.0, th).level == WARN
    assert stability_status(lce(-0.2), {"stiffness": margin(0.085)}, 0.0, th).level == ERROR
    assert stability_status(lce(-0.09), {}, 0.0, th).level == WARN


@pytest.mark.parametrize("kwargs, field", [
    ({"margin_warn": -0.1}, "margin_warn"), ({"margin_error": 0.2}, "margin_error"),
    ({"blade_deviation_error": 0.05}, "blade_deviation_error"), ({"stale_timeout_s": 0.0}, "stale_timeout_s"),
    ({"lce_warn": math.nan}, "lce_warn"),
])
def test_invalid_thresholds_named(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Thresholds(**kwargs)


def health(dk, dc, std=0.01, count=5000, calibrated=None):
    """A blade-health result; ``calibrated``: the published sigma (default: ``std``)."""
    dk, dc = np.asarray(dk, float), np.asarray(dc, float)
    shown = std if calibrated is None else calibrated
    return SimpleNamespace(stiffness_deviation=dk, stiffness_std=np.full_like(dk, std), damping_deviation=dc,
                           damping_std=np.full_like(dc, std), window_s=10.0, sample_count=count,
                           stiffness_std_calibrated=np.full_like(dk, shown), damping_std_calibrated=np.full_like(dc, shown))


def test_levels_allow_the_white_sigma_and_publish_the_calibrated_one():
    """The rules judge a deviation against the white-error sigma (the noise allowance); the message
    and the values show the calibrated sigma of the estimate."""
    h = health([0.0, 0.0, 0.0, 0.0], [0.0, 0.0, -0.2, 0.0], std=0.1, calibrated=0.04)
    statuses = blade_statuses(h, 4, TH)
    assert statuses[2].level == OK  # -20 % is within 3 x 0.1, though beyond 3 x 0.04
    values = dict(statuses[2].values)
    assert values["damping_std"] == "0.04" and values["damping_std_white"] == "0.1"
    h = health([0.0, 0.0, 0.0, 0.0], [0.0, 0.0, -0.98, 0.0], std=0.1, calibrated=0.04)
    assert "(±4.0%)" in blade_statuses(h, 4, TH)[2].message


def test_failed_damper_names_the_blade():
    h = health([0.0, 0.01, 0.0, 0.0], [0.0, 0.0, -0.98, 0.02])
    statuses = blade_statuses(h, 4, TH)
    assert [s.level for s in statuses] == [OK, OK, ERROR, OK]
    assert statuses[2].name == "gr_monitor: blade 3" and "damper lost" in statuses[2].message
    assert "worst blade" in statuses[2].message
    assert worst_blade(h, TH) == 3


def test_symmetric_drift_warns_on_every_blade():
    h = health([0.12, 0.12, 0.13, 0.12], [0.0] * 4)
    statuses = blade_statuses(h, 4, TH)
    assert all(s.level == WARN and "stiffness +1" in s.message for s in statuses)
    assert worst_blade(h, TH) == 3


def test_insignificant_or_small_deviations_are_ok():
    # large but uncertain (within 3 sigma), and significant but small
    assert worst_blade(health([0.2, 0, 0, 0], [0] * 4, std=0.1), TH) == 0
    assert worst_blade(health([0.05, 0, 0, 0], [0] * 4, std=0.001), TH) == 0
    assert all(s.level == OK for s in blade_statuses(health([0.05, 0, 0, 0], [0] * 4, std=0.001), 4, TH))


def test_blades_stale_without_data():
    statuses = blade_statuses(None, 3, TH)
    assert [s.name for s in statuses] == [blade_status_name(k) for k in range(3)]
    assert all(s.level == STALE for s in statuses)


def stats(**changes):
    base = dict(accepted=1000, rejected={"not_finite": 0, "wrong_length": 0}, gaps=0, last_gap_s=0.0,
                time_resets=0, rate_hz=1000.0, fault_age_s=math.inf, last_fault="none")
    base.update(changes)
    return SimpleNamespace(**base)


@pytest.mark.parametrize("s, message_age, valid_age, level, words", [
    (stats(), 0.0, 0.0, OK, "1000 Hz"),
    (stats(rejected={"not_finite": 3}, fault_age_s=1.0, last_fault="rejected not_finite"), 0.0, 0.0, WARN,
     "rejected not_finite"),
    (stats(rejected={"not_finite": 3}, fault_age_s=11.0, last_fault="rejected not_finite"), 0.0, 0.0, OK,
     "3 rejected"),
    (stats(gaps=1, last_gap_s=2.0, fault_age_s=0.5, last_fault="gap of 2.000 s"), 0.0, 0.0, WARN, "gap of 2.000 s"),
    (stats(), 3.0, 3.0, STALE, "no rotor-state message"),
    (stats(rejected={"wrong_length": 4000}, fault_age_s=0.0, last_fault="rejected wrong_length"), 0.0, 3.0, ERROR,
     "none accepted"),
])
def test_input_levels(s, message_age, valid_age, level, words):
    status = input_status(s, message_age, valid_age, TH)
    assert status.level == level and words in status.message, status.message
    assert dict(status.values)["accepted"] == "1000"


def test_combine_severity_order():
    assert combine([OK, STALE]) == STALE
    assert combine([STALE, WARN]) == WARN
    assert combine([WARN, ERROR, STALE]) == ERROR
    assert combine([]) == OK


@pytest.mark.parametrize("estimate, saturated, level, words", [
    (lce(0.002), True, WARN, "limit cycle: the equilibrium is unstable"),  # bounded by the saturated dampers
    (lce(0.2), True, ERROR, "unstable"),  # growing although saturated
    (lce(0.002, converged=False), True, ERROR, "identified rotor unstable"),  # no evidence of boundedness yet
    (lce(0.002), False, ERROR, "identified rotor unstable"),  # a linear rotor cannot hold a limit cycle
])
def test_unstable_equilibrium_of_saturated_dampers_is_a_limit_cycle(estimate, saturated, level, words):
    status = stability_status(estimate, {"damping": margin(0.0, multiplier=1.18)}, 0.0, TH,
                              saturated_dampers=saturated)
    assert status.level == level and words in status.message, status.message


def test_a_blade_warns_only_once_its_finding_has_held():
    """A 3-sigma excursion of a nominal estimate is short (docs/detection.md's nominal runs list the
    longest): WARN needs blade_warn_hold_s of it without a break; ERROR does not wait."""
    hold_s = TH.blade_warn_hold_s
    hold = BladeWarnHold(4)
    drifting = health([0.0, 0.15, 0.0, 0.0], [0.0, 0.0, 0.0, -0.7])
    nominal = health([0.0] * 4, [0.0] * 4)
    short = hold_s - 1.0
    for t in np.arange(0.0, short + 0.05, 0.1):
        hold.update(t, drifting, TH)
    levels = [s.level for s in blade_statuses(drifting, 4, TH, hold.held_s(short))]
    assert levels == [OK, OK, OK, ERROR]
    assert f"for {short:.1f} s of {hold_s:g}" in blade_statuses(drifting, 4, TH, hold.held_s(short))[1].message
    restart = short + 0.1
    hold.update(restart, nominal, TH)  # one break starts the hold again
    for t in np.arange(restart + 0.1, restart + hold_s - 0.05, 0.1):
        hold.update(t, drifting, TH)
    almost = restart + hold_s - 0.1
    assert blade_statuses(drifting, 4, TH, hold.held_s(almost))[1].level == OK
    held = restart + 0.1 + hold_s
    hold.update(held, drifting, TH)
    assert blade_statuses(drifting, 4, TH, hold.held_s(held))[1].level == WARN
    assert blade_statuses(drifting, 4, TH)[1].level == WARN  # without a hold: judged on its own


HELD = Growth(rate=0.0, rate_std=0.001, r2=0.1, span_s=7.75, diverging=False, held=True, held_ratio=250.0)


@pytest.mark.parametrize("saturated, estimate, margins, level", [
    (True, None, {}, WARN),  # saturated dampers: a limit cycle
    (False, None, {}, ERROR),  # a linear rotor's motion cannot stay grown
    (False, lce(-0.09), {}, WARN),  # the LCE reads stable: as for growth against it
    (False, lce(-0.09), {"stiffness": margin(0.6), "damping": margin(0.2)}, OK),  # both contradict: no finding
])
def test_motion_that_stays_grown_after_a_growth_is_a_finding(saturated, estimate, margins, level):
    status = stability_status(estimate, margins, 0.0, TH, saturated_dampers=saturated, growth=HELD)
    assert status.level == level, status.message
    assert ("stays 250 times its level" in status.message) == (level != OK)
    assert ("limit cycle held by the saturated dampers" in status.message) == (level != OK and saturated)
    assert dict(status.values)["growth_held_ratio"] == "250"


def test_a_paused_identification_contradicts_no_measured_growth():
    """With the identification paused (saturated dampers, no measured lag rate) the LCE and the
    margins judge the nominal rotor: stable readings of it do not hide measured growth."""
    growth = Growth(rate=0.5, rate_std=0.01, r2=0.99, span_s=7.75, diverging=True)
    both_stable = (lce(-0.09), {"stiffness": margin(0.6), "damping": margin(0.6)})
    assert stability_status(*both_stable, 0.0, TH, growth=growth).level == OK
    paused = stability_status(*both_stable, 0.0, TH, growth=growth, model_identified=False)
    assert paused.level == ERROR and "diverging" in paused.message
    held = stability_status(*both_stable, 0.0, TH, saturated_dampers=True, growth=HELD, model_identified=False)
    assert held.level == WARN and "limit cycle" in held.message


def test_held_motion_at_the_sensors_full_scale_is_an_error_whatever_the_dampers():
    clipped = Growth(rate=0.0, rate_std=0.001, r2=0.1, span_s=7.75, diverging=False, held=True, held_ratio=250.0,
                     clipped=True)
    for saturated in (True, False):
        status = stability_status(None, {}, 0.0, TH, saturated_dampers=saturated, growth=clipped,
                                  model_identified=False)
        assert status.level == ERROR and "full scale (clipped)" in status.message
