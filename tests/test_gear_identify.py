"""The landing gear's identification and the airframe-mode order test (grstab.gear_identify), on
simulated data from the rotor model and from the rotor on an airframe with one extra mode."""
import math

import numpy as np
import pytest

from grstab.gear_identify import GearIdentifier, HubEquations
from grstab.ingest import SampleBatch
from grstab.model import Airframe, AirframeMode, ltp_matrices
from grstab.presets import sanches2013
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


def identified(batch, window_s=60.0, chunk=1000):
    gear = GearIdentifier(ROTOR, RATE_HZ, window_s=window_s)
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
    """phi . theta = y + F: the hub rows of the rotor with gear (1 + theta) times the nominal one
    are the regression's, for any motion (the force F = 0 here)."""
    rng = np.random.default_rng(4)
    m, n = 50, ROTOR.n_dof
    theta = np.array([[-0.2, 0.3], [0.1, -0.5]])  # per axis [dK, dC]
    changed = ROTOR.replace(hub_stiffness=ROTOR.hub_stiffness * (1 + theta[:, 0]),
                            hub_damping=ROTOR.hub_damping * (1 + theta[:, 1]))
    psi, omega, rate = rng.uniform(0, 2 * np.pi, m), np.full(m, 31.0), rng.normal(0, 2.0, m)
    q, qd = rng.normal(0, 1e-2, (m, n)), rng.normal(0, 1e-1, (m, n))
    mass, damping, stiffness = ltp_matrices(changed, psi, omega[:, None], rate[:, None])
    # accelerations that satisfy the changed rotor's hub rows (the blade rows do not matter here)
    qdd = rng.normal(0, 1.0, (m, n))
    rhs = -(np.einsum("mij,mj->mi", damping[:, :2], qd) + np.einsum("mij,mj->mi", stiffness[:, :2], q)
            + np.einsum("mij,mj->mi", mass[:, :2, 2:], qdd[:, 2:]))
    qdd[:, :2] = rhs / changed.hub_mass
    phi, y = HubEquations(ROTOR).regression(psi, omega, q, qd, qdd, rate)
    np.testing.assert_allclose(np.einsum("mkp,kp->mk", phi, theta), y, rtol=1e-9, atol=1e-9 * np.abs(y).max())


def test_a_softer_gear_in_x_is_identified(softer_x):
    gear = softer_x.estimate()
    assert gear.sample_count > 3000 and gear.window_s > 35.0
    assert gear.stiffness_std[0] < 0.05  # precise enough for the check below to mean something
    assert abs(gear.stiffness_deviation[0] + 0.2) < 3.0 * gear.stiffness_std[0]
    for value, std in ((gear.stiffness_deviation[1], gear.stiffness_std[1]),
                       (gear.damping_deviation[0], gear.damping_std[0]), (gear.damping_deviation[1], gear.damping_std[1])):
        assert abs(value) < 3.0 * std and std < 0.5
    # only the significant deviation enters the margin's model
    np.testing.assert_allclose(gear.rotor.hub_stiffness, ROTOR.hub_stiffness * [1 + gear.stiffness_deviation[0], 1])
    np.testing.assert_array_equal(gear.rotor.hub_damping, ROTOR.hub_damping)


def test_the_nominal_gear_reads_nominal_and_no_mode_on_model_data(nominal, softer_x):
    for gear in nominal:
        result = gear.estimate()
        assert np.all(np.abs(result.stiffness_deviation) < 3.0 * result.stiffness_std)
        assert np.all(np.abs(result.damping_deviation) < 3.0 * result.damping_std)
    for gear in (*nominal, softer_x):  # three seeds of the model's own physics
        fit = gear.mode_test_input().run()
        assert not fit.found, fit
        assert fit.statistic < fit.threshold


def test_an_airframe_mode_is_found_with_its_parameters(with_mode):
    fit = with_mode.mode_test_input().run()
    assert fit.found, fit
    assert abs(fit.frequency_hz / Y_MODE.frequency_hz - 1.0) < 0.05
    assert abs(fit.frequency_hz - Y_MODE.frequency_hz) < 3.0 * fit.frequency_std
    assert abs(math.remainder(fit.direction - Y_MODE.direction, math.pi)) < math.radians(10.0)
    assert 0.5 * Y_MODE.mass < fit.mass < 2.0 * Y_MODE.mass
    assert 0.0 <= fit.damping_ratio < 0.3
    # the gear fitted jointly with the mode is the nominal one; alone it absorbs part of the mode
    assert np.all(np.abs(fit.stiffness_deviation) < 3.0 * fit.stiffness_std)
    alone = with_mode.estimate()
    assert abs(alone.stiffness_deviation[1]) > 3.0 * alone.stiffness_std[1]
    rotor, airframe = fit.coupled(ROTOR)
    assert airframe.modes == (fit.mode(),)
    np.testing.assert_array_equal(rotor.hub_stiffness, ROTOR.hub_stiffness)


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
