"""The landing gear's identification and the airframe-mode order test (grstab.gear_identify), on
simulated data from the rotor model and from the rotor on an airframe with one extra mode."""
import math

import numpy as np
import pytest

from grstab.gear_identify import GearEstimate, GearIdentifier, HubEquations
from grstab.ingest import SampleBatch
from grstab.model import Airframe, AirframeMode, coupled_ltp_matrices
from grstab.presets import hammond1974, sanches2013
from grstab.simulate import DEFAULT_EXCITATION, DEFAULT_NOISE_STD, RotorSimulator

ROTOR = sanches2013()
RATE_HZ = 1000.0
# a fuselage mode that matters for sanches2013: it takes its stiffness margin from 8.5 % to 6.0 %
Y_MODE = AirframeMode(frequency_hz=3.0, damping_ratio=0.05, mass=300.0, direction=0.5 * math.pi)


def simulate(rotor, seconds, seed, airframe=Airframe()):
    """The monitor's input from ``seconds`` of the default excitation and sensors."""
    sim = RotorSimulator(rotor, 1.0 / RATE_HZ, excitation=DEFAULT_EXCITATION, noise_std=DEFAULT_NOISE_STD, seed=seed,
                         airframe=airframe)
    s = sim.step(int(seconds * RATE_HZ))
    batch = SampleBatch.from_measured(s.time, s.azimuth, s.omega, s.measured)
    return batch.with_speed(omega_rate=np.zeros(len(batch)))


def identified(batch, window_s=60.0, chunk=1000, rotor=ROTOR):
    gear = GearIdentifier(rotor, RATE_HZ, window_s=window_s)
    for lo in range(0, len(batch), chunk):
        gear.update(batch.take(slice(lo, lo + chunk)))
    return gear


@pytest.fixture(scope="module")
def softer_x():
    """The rotor whose gear is 20 % softer in x than the monitor's, 40 s."""
    rotor = ROTOR.replace(hub_stiffness=ROTOR.hub_stiffness * np.array([0.8, 1.0]))
    return identified(simulate(rotor, 40.0, seed=1))


@pytest.fixture(scope="module")
def nominal():
    return [identified(simulate(ROTOR, 30.0, seed=seed)) for seed in (2, 3)]


@pytest.fixture(scope="module")
def with_mode():
    return identified(simulate(ROTOR, 60.0, seed=1, airframe=Airframe(modes=(Y_MODE,))))


def test_hub_rows_hold_exactly_for_a_changed_gear():
    """phi . theta = y + F: the hub rows of the rotor on a changed gear with turned principal axes
    (the coupled model's ``R diag(K) R^T``, ``R diag(C) R^T``) are the regression's for the
    matrices' deviations, for any motion (the force F = 0 here)."""
    rng = np.random.default_rng(4)
    m, n = 50, ROTOR.n_dof
    angle = math.radians(25.0)
    changed = ROTOR.replace(hub_stiffness=ROTOR.hub_stiffness * [0.8, 1.1], hub_damping=ROTOR.hub_damping * [1.3, 0.5])
    psi, omega, rate = rng.uniform(0, 2 * np.pi, m), 31.0, rng.normal(0, 2.0, m)
    q, qd = rng.normal(0, 1e-2, (m, n)), rng.normal(0, 1e-1, (m, n))
    mass, damping, stiffness = coupled_ltp_matrices(changed, Airframe(gear_axis_angle=angle), psi, omega, rate[:, None])
    # accelerations that satisfy the changed rotor's hub rows (the blade rows do not matter here)
    qdd = rng.normal(0, 1.0, (m, n))
    rhs = -(np.einsum("mij,mj->mi", damping[:, :2], qd) + np.einsum("mij,mj->mi", stiffness[:, :2], q)
            + np.einsum("mij,mj->mi", mass[:, :2, 2:], qdd[:, 2:]))
    qdd[:, :2] = rhs / changed.hub_mass
    # the turned gear's matrices as relative deviations: diagonal over the nominal, off-diagonal over the geometric mean
    theta = []
    for gear, nominal in ((changed.hub_stiffness, ROTOR.hub_stiffness), (changed.hub_damping, ROTOR.hub_damping)):
        rotation = Airframe(gear_axis_angle=angle).gear_rotation()
        matrix = rotation @ np.diag(gear) @ rotation.T
        theta += [matrix[0, 0] / nominal[0] - 1, matrix[0, 1] / math.sqrt(nominal.prod()), matrix[1, 1] / nominal[1] - 1]
    phi, y = HubEquations(ROTOR).regression(psi, np.full(m, omega), q, qd, qdd, rate)
    np.testing.assert_allclose(phi @ np.array(theta), y, rtol=1e-9, atol=1e-9 * np.abs(y).max())
    # and the principal axes and values come back from theta
    back = GearEstimate.from_fit(np.array(theta), np.eye(6) * 1e-6, ROTOR.hub_stiffness, ROTOR.hub_damping, 4.0)
    assert back.axis_angle == pytest.approx(angle, abs=1e-9)
    np.testing.assert_allclose(back.stiffness_deviation, [-0.2, 0.1], atol=1e-9)
    np.testing.assert_allclose(back.damping_deviation, [0.3, -0.5], atol=1e-9)


def test_a_softer_gear_in_x_is_identified(softer_x):
    gear = softer_x.estimate()
    assert gear.sample_count > 3000 and gear.window_s > 35.0
    assert gear.stiffness_std[0] < 0.05  # precise enough for the check below to mean something
    assert abs(gear.stiffness_deviation[0] + 0.2) < 3.0 * gear.stiffness_std[0]
    for value, std in ((gear.stiffness_deviation[1], gear.stiffness_std[1]),
                       (gear.damping_deviation[0], gear.damping_std[0]), (gear.damping_deviation[1], gear.damping_std[1])):
        assert abs(value) < 3.0 * std and std < 0.5
    assert abs(gear.axis_angle) < 3.0 * gear.axis_angle_std
    # only the significant deviation enters the margin's model, along x/y (the angle is not significant)
    rotor, airframe = gear.model(ROTOR)
    np.testing.assert_allclose(rotor.hub_stiffness, ROTOR.hub_stiffness * [1 + gear.stiffness_deviation[0], 1])
    np.testing.assert_array_equal(rotor.hub_damping, ROTOR.hub_damping)
    assert airframe.adds_nothing


def test_turned_gear_axes_are_identified():
    """The gear's principal axes 15 deg from x/y (the stiffnesses along them the nominal x and y
    ones): the angle comes back within 3 sigma, the principal stiffnesses nominal, the hub model
    fits and holds no mode; the margin's model turns the gear."""
    angle = math.radians(15.0)
    gear = identified(simulate(ROTOR, 30.0, seed=7, airframe=Airframe(gear_axis_angle=angle)))
    result = gear.estimate()
    assert abs(result.axis_angle - angle) < 3.0 * result.axis_angle_std and result.axis_angle_std < math.radians(2.0)
    assert np.all(np.abs(result.stiffness_deviation) < 3.0 * result.stiffness_std)
    fit = gear.mode_test_input().run()
    assert fit.fits and not fit.found, fit
    assert result.model(ROTOR)[1].gear_axis_angle == result.axis_angle


def test_the_nominal_gear_reads_nominal_and_no_mode_on_model_data(nominal, softer_x):
    for gear in nominal:
        result = gear.estimate()
        assert np.all(np.abs(result.stiffness_deviation) < 3.0 * result.stiffness_std)
        assert np.all(np.abs(result.damping_deviation) < 3.0 * result.damping_std)
    for gear in (*nominal, softer_x):  # three seeds of the model's own physics
        fit = gear.mode_test_input().run()
        assert not fit.found, fit
        assert fit.statistic < fit.threshold
        assert fit.fits and fit.fit_statistic < fit.fit_threshold and not fit.misfit
        # the gear alone fits: the margin's hub model is the sliding window's as it comes
        rotor, airframe = fit.hub_model(ROTOR, None)
        assert rotor is ROTOR and airframe.adds_nothing


@pytest.mark.parametrize("seed", [1, 4])
def test_a_gear_isotropic_in_stiffness_reads_nominal(seed):
    """hammond1974's gear has one stiffness in x and y and dampings a factor 2 apart: its principal
    axes are arbitrary (the angle is not significant), so the deviations are read along x/y; read
    along the arbitrary axes (at 40 deg here) the damping mixed x's and y's: dC_x -25 % +- 5 %."""
    rotor = hammond1974()
    result = identified(simulate(rotor, 60.0, seed=seed), rotor=rotor).estimate()
    assert abs(result.axis_angle) < 4.0 * result.axis_angle_std  # the angle is not significant
    for deviation, std in ((result.stiffness_deviation, result.stiffness_std),
                           (result.damping_deviation, result.damping_std)):
        assert np.all(np.abs(deviation) < 3.0 * std) and np.all(std < 0.2), result


@pytest.mark.parametrize("seed", [2, 3, 4])
def test_the_airframe_mode_is_found_on_more_seeds(seed):
    """The 3 Hz mode along y on other seeds: found, at its frequency and direction, its damping ratio
    off the refinement's floor (on the monitor's own input, seed 1, the refinement went to the
    floor, which rejected the mode until the grid's point was kept instead: bench/detection.py
    --mismatch airframe)."""
    fit = identified(simulate(ROTOR, 60.0, seed=seed, airframe=Airframe(modes=(Y_MODE,)))).mode_test_input().run()
    assert fit.found, fit
    assert abs(fit.frequency_hz / Y_MODE.frequency_hz - 1.0) < 0.05
    assert abs(math.remainder(fit.direction - Y_MODE.direction, math.pi)) < math.radians(10.0)
    assert fit.damping_ratio > 0.015  # not at the refinement's floor


def test_an_airframe_mode_is_found_with_its_parameters(with_mode):
    fit = with_mode.mode_test_input().run()
    assert fit.found, fit
    assert abs(fit.frequency_hz / Y_MODE.frequency_hz - 1.0) < 0.05
    assert abs(fit.frequency_hz - Y_MODE.frequency_hz) < 3.0 * fit.frequency_std
    assert abs(math.remainder(fit.direction - Y_MODE.direction, math.pi)) < math.radians(10.0)
    assert 0.5 * Y_MODE.mass < fit.mass < 2.0 * Y_MODE.mass
    assert 0.0 <= fit.damping_ratio < 0.3
    assert fit.fits and fit.fit_statistic < fit.fit_threshold
    # the gear fitted jointly with the mode is the nominal one; alone it absorbs part of the mode
    assert np.all(np.abs(fit.gear.stiffness_deviation) < 3.0 * fit.gear.stiffness_std)
    alone = with_mode.estimate()
    assert abs(alone.stiffness_deviation[1]) > 3.0 * alone.stiffness_std[1]
    rotor, airframe = fit.hub_model(ROTOR.replace(hub_stiffness=ROTOR.hub_stiffness * 2.0), None)
    assert airframe.modes == (fit.mode(),)
    np.testing.assert_array_equal(rotor.hub_stiffness, ROTOR.hub_stiffness)


def test_a_hub_model_that_does_not_fit_is_not_used():
    """A strongly hardening gear (3e5 1/m^2: +7.5 % stiffness at 0.5 mm, more as the hub moves):
    neither the linear gear nor gear and mode fit the hub rows; the margin's hub model is the
    nominal gear, whatever the sliding window identified."""
    gear = identified(simulate(ROTOR, 30.0, seed=1, airframe=Airframe(gear_hardening=np.full(2, 3e5))))
    fit = gear.mode_test_input().run()
    assert not fit.fits and not fit.found, fit
    assert fit.fit_statistic > fit.fit_threshold and fit.misfit.startswith("J test of the gear: J = ")
    identified_gear = ROTOR.replace(hub_stiffness=ROTOR.hub_stiffness * 1.3)
    rotor, airframe = fit.hub_model(identified_gear, Airframe(gear_axis_angle=0.1))
    np.testing.assert_array_equal(rotor.hub_stiffness, ROTOR.hub_stiffness)
    assert airframe.adds_nothing


def test_the_order_test_needs_continuous_data(with_mode):
    gear = GearIdentifier(ROTOR, RATE_HZ, window_s=60.0)
    fit = gear.mode_test_input().run()
    assert not fit.found and "needs 23 s of continuous data, has 0.0 s" in fit.reason
    with pytest.raises(ValueError, match="no airframe mode"):
        fit.mode()


def test_absent_hub_channels_pause_the_gear():
    batch = simulate(ROTOR, 2.0, seed=5)
    q = batch.q.copy()
    q[:, :2] = np.nan  # no hub displacement sensor
    gear = identified(SampleBatch(batch.stamps, batch.azimuth, batch.omega, q, batch.qd, batch.qdd, batch.omega_rate))
    result = gear.estimate()
    assert result.sample_count == 0 and "hub and lag channel" in gear.paused
    np.testing.assert_array_equal(result.stiffness_deviation, 0.0)
    np.testing.assert_array_equal(result.stiffness_std, 1.0)  # the prior


def test_old_data_leave_the_window_exactly():
    batch = simulate(ROTOR, 24.0, seed=6)
    long_window = identified(batch, window_s=12.0)
    fresh = identified(batch.take(slice(12000, None)), window_s=12.0)
    a, b = long_window.estimate(), fresh.estimate()
    # the fresh identifier primes its instruments on its first rows: the window differs by those only
    np.testing.assert_allclose(a.stiffness_deviation, b.stiffness_deviation, atol=0.2 * a.stiffness_std.max())


def test_window_must_hold_blocks():
    with pytest.raises(ValueError, match="window_s: must be at least 2 s"):
        GearIdentifier(ROTOR, RATE_HZ, window_s=1.0)


def test_constant_sensor_biases_do_not_move_the_hub_models_fit():
    """Hub sensors with constant biases (3e-2 m/s^2 = 3 mg on the accelerometers, 9 sigma of their
    noise on the displacement and velocity): the hub model fits and no mode is found, as without
    them (the instruments are demeaned over the stretch: a constant per axis in the hub rows).
    Before that, these biases read J = 124 > 106.8 here (a misfit, WARN) against 68 without."""
    from grstab.sensors import ChannelSensor, IDEAL_NOISE_STD, SensorModel

    def fit_with(bias_factor):
        channels = {c: ChannelSensor(noise_std=IDEAL_NOISE_STD[c],
                                     bias_std=bias_factor * (3e-2 if c == "hub_acceleration" else 9.0 * IDEAL_NOISE_STD[c])
                                     if c.startswith("hub") else 0.0)
                    for c in IDEAL_NOISE_STD}
        sim = RotorSimulator(ROTOR, 1.0 / RATE_HZ, excitation=DEFAULT_EXCITATION, sensors=SensorModel("biased", channels),
                             seed=6)
        s = sim.step(int(40.0 * RATE_HZ))
        batch = SampleBatch.from_measured(s.time, s.azimuth, s.omega, s.measured).with_speed(omega_rate=np.zeros(len(s.time)))
        return identified(batch).mode_test_input().run()

    for fit in (fit_with(1.0), fit_with(0.0)):  # (the bias draws change the noise's realisation too)
        assert fit.fits and not fit.found and fit.statistic < fit.threshold, fit


def _evidence(parameters, std, stamp, window_s=60.0):
    from grstab.gear_identify import ModeEvidence
    return ModeEvidence(np.asarray(parameters, float), np.diag(1.0 / np.asarray(std, float) ** 2), stamp, window_s)


PARAMETERS = [0.0] * 6 + [300.0, 0.5 * math.pi, 3.0, 0.05]
STD = [0.01] * 6 + [50.0, 0.05, 0.05, 0.02]


def test_pooled_mode_evidence_is_the_precision_weighted_mean_with_forgetting():
    """Two tests 60 s apart (no shared data): the pool is their precision-weighted mean, the older's
    information decayed by exp(-60 / MODE_MEMORY_S); half a window apart the newer counts half."""
    from grstab.gear_identify import MODE_MEMORY_S
    older = _evidence(PARAMETERS, STD, 100.0)
    moved = np.array(PARAMETERS) + np.array([0.005] * 6 + [40.0, 0.03, 0.04, 0.02])
    for dt, new_weight in ((60.0, 1.0), (30.0, 0.5)):
        pool = older.pooled(_evidence(moved, STD, 100.0 + dt))
        old_weight = math.exp(-dt / MODE_MEMORY_S)
        expected = (old_weight * np.array(PARAMETERS) + new_weight * moved) / (old_weight + new_weight)
        np.testing.assert_allclose(pool.parameters, expected, rtol=1e-9)
        np.testing.assert_allclose(np.sqrt(np.diag(pool.covariance())), np.array(STD) / math.sqrt(old_weight + new_weight),
                                   rtol=1e-9)
        assert pool.stamp == 100.0 + dt


def test_two_inconsistent_fits_start_the_pool_again_and_the_direction_is_an_axis():
    """One fit inconsistent with the pool is held out (the pool stays); a second one that agrees
    with it starts the pool again from the two; one that agrees with the pool instead clears it."""
    older = _evidence(PARAMETERS, STD, 100.0)
    other_mode = np.array(PARAMETERS)
    other_mode[8] = 6.0  # another mode: 60 sigma away in frequency
    newer = _evidence(other_mode, STD, 160.0)
    held = older.pooled(newer)
    np.testing.assert_array_equal(held.parameters, older.parameters)
    assert held.stamp == older.stamp and held.suspect is newer
    again = held.pooled(_evidence(other_mode, STD, 220.0))
    np.testing.assert_allclose(again.parameters, other_mode, rtol=1e-12)
    assert again.suspect is None and again.stamp == 220.0
    assert np.all(np.diag(again.covariance()) < np.array(STD) ** 2)  # both fits pooled
    cleared = held.pooled(_evidence(PARAMETERS, STD, 220.0))
    np.testing.assert_allclose(cleared.parameters, PARAMETERS, rtol=1e-12)
    assert cleared.suspect is None
    # the same axis, read on the other side of pi: pooled, not averaged to pi/2 away
    near_zero = _evidence(PARAMETERS[:7] + [0.02, 3.0, 0.05], STD, 0.0)
    near_pi = _evidence(PARAMETERS[:7] + [math.pi - 0.02, 3.0, 0.05], STD, 60.0)
    pooled_direction = near_zero.pooled(near_pi).parameters[7]
    assert abs(math.remainder(pooled_direction, math.pi)) < 0.02


def test_successive_order_tests_pool_the_found_mode(with_mode):
    """Three order tests on successive 60 s stretches of one run with the 3 Hz mode: each pooled
    with the last outcome; the pool's sigma of the damping ratio and the frequency shrink, and
    the truth stays within 3 sigma of it. A test that does not run (too little data) carries the
    pool on."""
    batch = simulate(ROTOR, 150.0, seed=5, airframe=Airframe(modes=(Y_MODE,)))
    gear = GearIdentifier(ROTOR, RATE_HZ, window_s=60.0)
    previous, fits = None, []
    for lo in range(0, len(batch), 1000):
        gear.update(batch.take(slice(lo, lo + 1000)))
        if (lo // 1000 + 1) % 30 == 0 and lo >= 59000:  # a test every 30 s once the window is full
            previous = gear.mode_test_input().run(previous)
            fits.append(previous)
    found = [fit for fit in fits if fit.found]
    assert len(found) >= 2, fits
    assert found[-1].damping_ratio_std < found[0].damping_ratio_std
    assert found[-1].frequency_std < found[0].frequency_std
    assert abs(found[-1].damping_ratio - Y_MODE.damping_ratio) < 3.0 * found[-1].damping_ratio_std
    assert abs(found[-1].frequency_hz - Y_MODE.frequency_hz) < 3.0 * found[-1].frequency_std
    short = GearIdentifier(ROTOR, RATE_HZ, window_s=60.0)
    short.update(batch.take(slice(0, 5000)))
    carried = short.mode_test_input().run(found[-1])
    assert not carried.found and carried.reason and carried.evidence is found[-1].evidence


@pytest.mark.parametrize("seed", [3, 4])
def test_a_short_stretch_confirms_the_pooled_mode_the_grid_misses(with_mode, seed):
    """26 s of the 3 Hz mode: the grid's D falls short of its Bonferroni bound (29.6), so alone
    the test finds nothing; with an earlier test's pool it is tested at the pooled mode, where D
    beats chi-square(1)'s 15.1: found, marked confirmed, the hub model keeps the mode."""
    pool = with_mode.mode_test_input().run()
    assert pool.found and not pool.confirmed
    gear = identified(simulate(ROTOR, 26.0, seed=seed, airframe=Airframe(modes=(Y_MODE,))))
    alone = gear.mode_test_input().run()
    assert not alone.found and alone.statistic < alone.threshold
    confirmed = gear.mode_test_input().run(pool)
    assert confirmed.found and confirmed.confirmed, confirmed
    assert confirmed.statistic > confirmed.threshold and confirmed.threshold < alone.threshold
    assert abs(confirmed.frequency_hz / Y_MODE.frequency_hz - 1.0) < 0.05
    _, airframe = confirmed.hub_model(ROTOR, None)
    assert len(airframe.modes) == 1


@pytest.mark.parametrize("seed", [2, 3])
def test_a_pooled_mode_is_not_confirmed_on_data_without_it(with_mode, seed):
    """The model's own physics (no airframe mode) with the pool of a 3 Hz mode: D at the pooled
    point stays below chi-square(1)'s quantile; the test carries the pool on, unfound."""
    pool = with_mode.mode_test_input().run()
    fit = identified(simulate(ROTOR, 26.0, seed=seed)).mode_test_input().run(pool)
    assert not fit.found and not fit.confirmed and fit.reason, fit
    assert fit.evidence is pool.evidence
