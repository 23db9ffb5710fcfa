"""The landing gear in the monitor pipeline: the identified gear in the margin checks, the
airframe-mode order test with the checks, the status "gr_monitor: landing gear"."""
import dataclasses
import math

import numpy as np
import pytest

from grstab import diagnostics
from grstab.gear_identify import ModeFit
from grstab.margin import mu_margin
from grstab.model import Airframe
from grstab.pipeline import MonitorConfig, MonitorPipeline
from grstab.presets import hammond1974
from grstab.scheduling import MarginRequest, UnstableNominal, check_margins, compute_margins
from test_gear_identify import ROTOR, Y_MODE, simulate
from test_pipeline import FakeExecutor  # records the requests; their futures complete when the test says so

CONFIG = MonitorConfig(margin_period_s=0.0)  # checks only when asked for (below)


def monitored(batch, config=CONFIG):
    """The pipeline after ``batch`` and one margin check asked for at its end: (pipeline, request)."""
    executor = FakeExecutor()
    pipe = MonitorPipeline(ROTOR, config, margin_executor=executor)
    pipe.ingest(batch.take(slice(0, len(batch) - 200)))
    pipe.request_margin_check()
    pipe.ingest(batch.take(slice(len(batch) - 200, None)))
    assert len(executor.requests) == 1
    return pipe, executor.requests[0]


def status(pipe, name):
    return next(s for s in pipe.statuses() if s.name == name)


def values(s):
    return dict(s.values)


@pytest.fixture(scope="module")
def softer_x():
    rotor = ROTOR.replace(hub_stiffness=ROTOR.hub_stiffness * np.array([0.8, 1.0]))
    return monitored(simulate(rotor, 40.0, seed=1))


def test_a_softer_gear_warns_and_goes_into_the_margin_check(softer_x):
    pipe, request = softer_x
    gear = status(pipe, diagnostics.GEAR)
    assert gear.level == diagnostics.WARN and "stiffness x -" in gear.message, gear.message
    dk, dk_std = float(values(gear)["dK_x"]), float(values(gear)["dK_x_std"])
    assert abs(dk + 0.2) < 3.0 * dk_std
    assert float(values(gear)["dK_y"]) == pytest.approx(0.0, abs=3.0 * float(values(gear)["dK_y_std"]))
    # the check's rotor has the identified gear, the blades as identified; the order test goes with it
    assert request.rotor.hub_stiffness[0] == pytest.approx(ROTOR.hub_stiffness[0] * (1.0 + dk), rel=1e-3)  # dk: 4 digits
    assert request.rotor.hub_stiffness[1] == ROTOR.hub_stiffness[1]
    assert request.mode_test is not None and request.mode_test.false_rate == CONFIG.gear_mode_false_rate
    # no other status raises anything about it
    assert all(s.level in (diagnostics.OK, diagnostics.STALE) for s in pipe.statuses()[1:5])


def test_the_nominal_gear_reads_ok_and_its_status_is_stale_before_data():
    pipe = MonitorPipeline(ROTOR, CONFIG)
    assert status(pipe, diagnostics.GEAR).level == diagnostics.STALE
    pipe.ingest(simulate(ROTOR, 12.0, seed=2))
    gear = status(pipe, diagnostics.GEAR)
    assert gear.level == diagnostics.OK and "nominal within 4 sigma or 15%" in gear.message
    assert int(values(gear)["sample_count"]) > 1000


def test_gear_thresholds_are_parameters():
    config = MonitorConfig.from_parameters({"gear_deviation_warn": 0.5, "gear_sigma": 2.0, "gear_window_s": 30.0})
    assert config.thresholds.gear_deviation_warn == 0.5 and config.thresholds.gear_sigma == 2.0
    with pytest.raises(ValueError, match="gear_mode_false_rate: must be in"):
        MonitorConfig.from_parameters({"gear_mode_false_rate": 0.5})


def test_the_check_runs_on_a_rotor_without_lag_springs():
    """The nominal's Floquet check takes the request's own set (hammond1974 has no stiffness one)."""
    weak = hammond1974().aged(damping_deviation=-0.9)  # unstable: the check stops at the Floquet multiplier
    result = compute_margins(MarginRequest(weak, weak.omega_nominal, (("damping", (0, 1, 2, 3)),), 8, "foh"))[0]
    assert isinstance(result, UnstableNominal) and result.floquet_max_multiplier_nominal >= 1.0


@pytest.mark.slow
def test_a_found_airframe_mode_brings_the_margin_to_the_coupled_models():
    """The rotor on an airframe with a 3 Hz mode along y: the order test before the check finds it,
    and the stiffness margin on the coupled model is closer to the truth's than the rotor's alone."""
    pipe, request = monitored(simulate(ROTOR, 60.0, seed=1, airframe=Airframe(modes=(Y_MODE,))),
                              dataclasses.replace(CONFIG, n_h=12))
    checked = check_margins(request)  # the worker's job: the order test, then the margins
    with_mode, fit = checked[0], checked[0].mode_fit
    assert fit.found, fit
    without = check_margins(dataclasses.replace(request, sets=request.sets[:1], mode_test=None))[0]
    truth = mu_margin(ROTOR, request.omega, "stiffness", n_h=12, airframe=Airframe(modes=(Y_MODE,))).margin
    print(f"\nstiffness margin: truth {truth:.4f}, with the found mode {with_mode.result.margin:.4f} "
          f"({fit.frequency_hz:.3f} Hz, zeta {fit.damping_ratio:.3f}, {fit.mass:.0f} kg, {math.degrees(fit.direction):.1f} deg), "
          f"without {without.result.margin:.4f}")
    assert abs(with_mode.result.margin - truth) < abs(without.result.margin - truth)
    # the status names the mode once the check's result is in
    pipe.executor.futures[0].set_result(checked)
    pipe.poll()
    assert pipe.mode_fit is fit
    gear = status(pipe, diagnostics.GEAR)
    assert "airframe mode found" in gear.message and values(gear)["mode_found"] == "True"
    assert float(values(gear)["mode_frequency_hz"]) == pytest.approx(Y_MODE.frequency_hz, rel=0.05)


def test_turned_gear_axes_read_ok_and_turn_the_checks_gear():
    """The gear's principal axes 15 deg from x/y: the identified angle within 3 sigma, the landing
    gear nominal along them, and the check on the turned gear reads the rotor's margin (turning
    the gear of a rotor of identical blades does not change it): no stability WARN."""
    angle = math.radians(15.0)
    pipe, request = monitored(simulate(ROTOR, 40.0, seed=3, airframe=Airframe(gear_axis_angle=angle)),
                              dataclasses.replace(CONFIG, n_h=12))
    gear = status(pipe, diagnostics.GEAR)
    identified, std = float(values(gear)["axis_angle_deg"]), float(values(gear)["axis_angle_std_deg"])
    assert abs(identified - 15.0) < 3.0 * std and gear.level == diagnostics.OK, gear.message
    assert "principal axes +1" in gear.message
    assert request.airframe.gear_axis_angle == pytest.approx(math.radians(identified), abs=1e-4)  # 4 digits
    checked = check_margins(dataclasses.replace(request, sets=request.sets[:1]))
    assert checked[0].mode_fit.fits and not checked[0].mode_fit.found
    pipe.executor.futures[0].set_result(checked)
    pipe.poll()
    stability = status(pipe, diagnostics.STABILITY)
    assert stability.level == diagnostics.OK, stability.message


def test_a_hub_model_misfit_warns_and_the_check_keeps_the_nominal_gear():
    """A strongly hardening gear (3e5 1/m^2): the goodness-of-fit test rejects the hub model, the
    landing-gear status says so and the check's hub model is the nominal gear."""
    pipe, request = monitored(simulate(ROTOR, 30.0, seed=1, airframe=Airframe(gear_hardening=np.full(2, 3e5))),
                              dataclasses.replace(CONFIG, n_h=6))
    assert request.rotor.hub_stiffness[0] > 1.2 * ROTOR.hub_stiffness[0]  # the window's gear: the hardened one
    single = dataclasses.replace(request, sets=request.sets[:1])
    checked = check_margins(single)
    fit = checked[0].mode_fit
    assert not fit.fits and not fit.found and fit.misfit
    nominal_gear = compute_margins(dataclasses.replace(single, rotor=request.rotor.replace(
        hub_stiffness=ROTOR.hub_stiffness, hub_damping=ROTOR.hub_damping), airframe=None, mode_test=None))
    assert checked[0].result.margin == nominal_gear[0].margin
    pipe.executor.futures[0].set_result(checked)
    pipe.poll()
    gear = status(pipe, diagnostics.GEAR)
    assert gear.level == diagnostics.WARN and gear.message.startswith("hub model does not fit the data: J test"), gear.message
    assert values(gear)["hub_model_fits"] == "False"
    # the margins rest on a hub model that does not fit: the stability level says so, never a confident OK
    stability = status(pipe, diagnostics.STABILITY)
    assert stability.level == diagnostics.WARN, stability.message
    assert "model does not fit the data" in stability.message and "hub rows: J test" in stability.message
    assert values(stability)["model_fit"].startswith("misfit: ") and "hub rows: J test" in values(stability)["model_fit"]


def test_the_order_test_runs_once_half_the_gear_window_is_new_data():
    """The order test (about 1 s of CPU) goes with the first check, again while it had too little
    data, then once ``gear_window_s / 2`` of data is new; the checks in between take its last
    outcome (the worker's hub model is chosen by it: :func:`grstab.scheduling.check_margins`)."""
    from test_pipeline import fake_result

    executor = FakeExecutor()
    pipe = MonitorPipeline(ROTOR, dataclasses.replace(CONFIG, margin_period_s=2.0, gear_window_s=20.0),
                           margin_executor=executor)
    short = ModeFit(False, math.nan, 29.6, reason="needs 23 s of continuous data, has 3.0 s")
    ran = ModeFit(False, 3.0, 29.6, fits=True)
    batch = simulate(ROTOR, 36.0, seed=4)
    for lo in range(0, len(batch), 500):
        pipe.ingest(batch.take(slice(lo, lo + 500)))
        for request, future in zip(executor.requests, executor.futures):
            if not future.done():
                fit = (short if len(executor.requests) == 1 else ran) if request.mode_test is not None else request.mode_fit
                future.set_result([dataclasses.replace(fake_result(0.2), mode_fit=fit)] * len(request.sets))
        pipe.poll()
    tested = [i for i, r in enumerate(executor.requests) if r.mode_test is not None]
    assert len(executor.requests) >= 12 and tested[:2] == [0, 1], tested  # the first had too little data
    stamps = [pipe_stamp for pipe_stamp in (executor.requests[i].mode_test.rows[-1, 0] for i in tested)]
    assert all(later - earlier >= 10.0 - 0.5 for earlier, later in zip(stamps[1:], stamps[2:])), stamps
    assert len(tested) <= 2 + math.ceil((stamps[-1] - stamps[1]) / 10.0) + 1, tested
    for i, r in enumerate(executor.requests):
        if i not in tested:
            assert r.mode_fit is (ran if i > 1 else short), i
    assert pipe.mode_fit is ran


def test_a_blade_deviation_enters_the_checks_once_it_has_held():
    """A blade whose damper is 50 % low from the start: the checks keep its design damping until its
    deviation has been significant for ``margin_deviation_hold_s`` without a break, and the check
    after that (an event, not the next period) is made with it (a transient 3-sigma excursion of a
    nominal blade does not move a check's rotor)."""
    from test_pipeline import fake_result

    executor = FakeExecutor()
    config = MonitorConfig()  # the defaults: checks every 10 s, a 2 s hold
    pipe = MonitorPipeline(ROTOR, config, margin_executor=executor)
    batch = simulate(ROTOR.aged(damping_deviation=[-0.5, 0.0, 0.0, 0.0]), 16.0, seed=5)
    significant_since, starts = [], []
    since = math.nan
    for lo in range(0, len(batch), 100):
        pipe.ingest(batch.take(slice(lo, lo + 100)))
        idf = pipe.identified
        if abs(idf.damping_deviation[0]) > config.margin_deviation_sigma * idf.damping_std[0]:
            since = since if math.isfinite(since) else float(batch.stamps[min(lo + 99, len(batch) - 1)])
        else:
            since = math.nan
        for future in executor.futures[len(starts):]:
            starts.append((float(batch.stamps[min(lo + 99, len(batch) - 1)]), since))
            future.set_result([fake_result(0.2)] * len(executor.requests[len(starts) - 1].sets))
        pipe.poll()
    with_blade = [i for i, r in enumerate(executor.requests) if r.rotor.lag_damping[0] != ROTOR.lag_damping[0]]
    assert with_blade, starts
    first = with_blade[0]
    stamp, held_since = starts[first]
    assert stamp - held_since >= config.margin_deviation_hold_s - 0.15, (starts, with_blade)
    assert stamp - held_since <= config.margin_deviation_hold_s + config.margin_min_spacing_s + 0.2, (starts, with_blade)
    assert executor.requests[first].rotor.lag_damping[0] < 0.8 * ROTOR.lag_damping[0]
    assert pipe.margin_reasons["moved"] >= 1
    for stamp, held_since in starts[:first]:  # before: not yet held long enough (or not significant)
        assert not stamp - held_since >= config.margin_deviation_hold_s + 0.15, starts


def test_a_deviation_below_the_margins_sigma_stays_out_of_the_checks():
    """The same damper 50 % low, with the margins' gate ``margin_deviation_sigma`` set beyond what
    16 s of data give it (while it is in the identified model at ``id_model_sigma``): no check's
    rotor takes it; with the gate at the model's own 3 sigma the checks do."""
    from test_pipeline import fake_result

    batch = simulate(ROTOR.aged(damping_deviation=[-0.5, 0.0, 0.0, 0.0]), 16.0, seed=5)
    taken = {}
    for gate in (3.0, 100.0):
        executor = FakeExecutor()
        pipe = MonitorPipeline(ROTOR, MonitorConfig(margin_deviation_sigma=gate), margin_executor=executor)
        in_model = False
        for lo in range(0, len(batch), 100):
            pipe.ingest(batch.take(slice(lo, lo + 100)))
            in_model |= bool(pipe.identified.rotor.lag_damping[0] != ROTOR.lag_damping[0])
            for future in executor.futures:
                if not future.done():
                    future.set_result([fake_result(0.2)] * len(executor.requests[0].sets))
            pipe.poll()
        assert in_model
        taken[gate] = any(r.rotor.lag_damping[0] != ROTOR.lag_damping[0] for r in executor.requests)
    assert taken == {3.0: True, 100.0: False}


def test_the_first_order_margin_reads_only_the_held_deviations():
    """Between checks the first-order margin (grstab.forecast) moves with the deviations a check
    made now would take: a blade's damper 50 % low from the start leaves it at the check's value
    until its deviation has held for ``margin_deviation_hold_s``, then takes it (the first check's
    plane only: the later checks never complete). (A 1 s excursion of
    a nominal blade's damping estimate had read a 13.6 % damping margin as 1.3 %: ERROR.)"""
    from grstab.forecast import BoundaryPlane
    from test_pipeline import fake_result

    executor = FakeExecutor()
    config = MonitorConfig()
    pipe = MonitorPipeline(ROTOR, config, margin_executor=executor)
    batch = simulate(ROTOR.aged(damping_deviation=[-0.5, 0.0, 0.0, 0.0]), 12.0, seed=5)
    readings, completed, since = [], 0, math.nan
    for lo in range(0, len(batch), 100):
        pipe.ingest(batch.take(slice(lo, lo + 100)))
        for request, future in list(zip(executor.requests, executor.futures))[completed:1]:  # the first only
            deviation = dict(request.deviations)["damping"]
            plane = BoundaryPlane("damping", (0, 1, 2, 3), 0.2, -np.ones(4), deviation)  # less damping: less margin
            results = [dataclasses.replace(fake_result(0.2), plane=plane if uncertain == "damping" else None)
                       for uncertain, _ in request.sets]
            future.set_result(results)
            completed += 1
        pipe.poll()
        idf = pipe.identified
        if abs(idf.damping_deviation[0]) > config.margin_deviation_sigma * idf.damping_std[0]:
            since = since if math.isfinite(since) else pipe.data_time
        else:
            since = math.nan
        held_s = pipe.data_time - since if math.isfinite(since) else -math.inf
        if "damping" in pipe.forecasts and pipe.planes["damping"].deviation[0] == 0.0:  # a check without it
            readings.append((pipe.data_time, held_s, pipe.forecasts["damping"].margin))
    hold = config.margin_deviation_hold_s
    # as long as blade 1's estimate has not held, the first-order margin is the check's own exactly
    # (the reading before moved with every estimate, significant or not); once held, it takes it
    unheld = [r for r in readings if r[1] < hold - 0.15]
    taken = [r for r in readings if r[1] >= hold + 0.15]
    assert unheld and all(r[2] == pytest.approx(0.2, abs=1e-12) for r in unheld), unheld
    assert taken and all(r[2] < 0.2 - 0.05 for r in taken), taken  # 0.2 - 0.25 * 0.5 or so
