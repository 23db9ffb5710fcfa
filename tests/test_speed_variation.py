"""A varying rotor speed: the simulator's speed profiles, the monitor's speed rate, and the monitor
on a healthy rotor whose governor hunts (no ROS).

The reference for the monitor is the truth: a healthy rotor (no aging) must read healthy. Before
the speed change's ``Omega'`` terms were in the model, +-0.75 % hunting at 0.3 Hz drove the
identified lag stiffness to -100 % on every blade and the level to ERROR within seconds; the last
test shows what the rate term is worth on the same data.
"""
import math

import numpy as np
import pytest

from grstab import diagnostics
from grstab.estimate import SpeedForRate, SpeedRate
from grstab.identify import SlidingWindowIdentifier
from grstab.pipeline import MonitorConfig, MonitorPipeline, SampleBatch
from grstab.presets import sanches2013
from grstab.scheduling import DataTimeExecutor
from grstab.simulate import (DEFAULT_EXCITATION, DEFAULT_INITIAL_LAG_RAD, DEFAULT_NOISE_STD, RotorSimulator,
                             SpeedProfile, SpeedVariation)

ROTOR = sanches2013()
HUNTING = SpeedVariation(hunting_fraction=0.0075, hunting_hz=0.3)


@pytest.mark.parametrize("variation", [HUNTING, SpeedVariation(random_fraction=0.005, seed=4),
                                       SpeedVariation(hunting_fraction=0.01, hunting_hz=1.0, random_fraction=0.004,
                                                      start_s=0.7)])
def test_speed_profile_is_consistent(variation):
    """Azimuth, speed and rate are one another's integral and derivative (finite differences),
    a run-up included; the variation starts at zero; the random one has the asked mean square."""
    speed = SpeedProfile(20.0, 31.4, ramp_start=1.0, ramp_duration=2.0, variation=variation)
    t = np.linspace(0.0, 40.0, 400001)
    dt = t[1] - t[0]
    psi, omega, rate = speed.azimuth(t), speed.omega(t), speed.omega_rate(t)
    np.testing.assert_allclose(np.diff(psi) / dt, 0.5 * (omega[1:] + omega[:-1]), atol=1e-6)
    smooth = (np.abs(t[1:-1] - 1.0) > 2 * dt) & (np.abs(t[1:-1] - 3.0) > 2 * dt) & (np.abs(t[1:-1] - variation.start_s) > 2 * dt)
    np.testing.assert_allclose(((omega[2:] - omega[:-2]) / (2 * dt))[smooth], rate[1:-1][smooth], atol=1e-4)
    assert variation.fraction(variation.start_s) == 0.0
    if variation.random_fraction and not variation.hunting_fraction:
        assert np.sqrt(np.mean(variation.fraction(t) ** 2)) == pytest.approx(variation.random_fraction, rel=0.25)


def test_a_live_change_of_the_variation_keeps_azimuth_and_speed_continuous():
    sim = RotorSimulator(ROTOR, 1e-3, speed=SpeedProfile(ROTOR.omega_nominal, variation=HUNTING))
    sim.step(1234)
    t = sim.time
    before = sim.speed
    sim.set_speed(variation=SpeedVariation(hunting_fraction=0.02, hunting_hz=1.3, start_s=t))
    assert float(sim.speed.azimuth(t)) == pytest.approx(float(before.azimuth(t)), abs=1e-9)
    # the new variation starts at zero: the speed steps by the old one's value at t, at most its amplitude
    assert abs(float(sim.speed.omega(t)) - float(before.omega(t))) <= HUNTING.hunting_fraction * ROTOR.omega_nominal
    assert float(sim.speed.omega(t)) == pytest.approx(ROTOR.omega_nominal)


@pytest.mark.parametrize("bad", [dict(hunting_fraction=-0.01), dict(hunting_fraction=0.5), dict(hunting_hz=0.0),
                                 dict(random_low_hz=3.0, random_high_hz=2.0), dict(random_fraction=math.nan)])
def test_speed_variation_refuses_what_is_not_a_running_rotor(bad):
    with pytest.raises(ValueError, match=next(iter(bad)).split("_")[0]):
        SpeedVariation(**bad)


def test_speed_rate_is_exact_on_a_parabola_across_chunks_and_uneven_stamps():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.8e-3, 1.2e-3, 500))
    omega = 30.0 + 2.0 * t - 7.0 * t**2
    rate = SpeedRate()
    pieces = [rate(t[lo:hi], omega[lo:hi]) for lo, hi in ((0, 1), (1, 2), (2, 77), (77, 500))]
    got = np.concatenate(pieces)
    np.testing.assert_allclose(got[2:], 2.0 - 14.0 * t[2:], rtol=1e-9)
    assert got[0] == 0.0 and got[1] == pytest.approx((omega[1] - omega[0]) / (t[1] - t[0]))
    rate.reset()
    assert rate(t[:1], omega[:1])[0] == 0.0
    # a constant speed's rate is exactly 0, not round-off: the outlier test compares residuals
    # with their recent median, which is round-off itself on noise-free data
    assert not SpeedRate()(t, np.full(t.size, 10 * math.pi)).any()


def hunting_stream(seconds, seed=2, variation=HUNTING):
    state0 = np.zeros(ROTOR.n_states)
    state0[2] = DEFAULT_INITIAL_LAG_RAD
    sim = RotorSimulator(ROTOR, 1e-3, speed=SpeedProfile(ROTOR.omega_nominal, variation=variation),
                         excitation=DEFAULT_EXCITATION, noise_std=DEFAULT_NOISE_STD, seed=seed, initial_state=state0)
    s = sim.step(int(round(seconds * 1000)))
    return SampleBatch.from_measured(s.time, s.measured_azimuth, s.measured_omega, s.measured)


def test_a_healthy_rotor_with_a_hunting_governor_reads_healthy():
    """+-0.75 % at 0.3 Hz on the healthy sanches2013 rotor, the monitor at its defaults with its μ
    checks (their latency in data time): no WARN or ERROR once warmed up, the identified
    deviations near zero, the margins computed at the running speed (near the nominal)."""
    pipe = None
    executor = DataTimeExecutor(lambda: pipe.data_time)
    pipe = MonitorPipeline(ROTOR, MonitorConfig(), margin_executor=executor)
    batch = hunting_stream(24.0)
    levels = []
    for lo in range(0, len(batch), 1000):
        pipe.ingest(batch.take(slice(lo, lo + 1000)))
        levels.append((pipe.data_time, pipe.statuses()[0].level, pipe.statuses()[0].message))
    after_warm_up = [(t, level, msg) for t, level, msg in levels if t >= 12.0]
    assert all(level == diagnostics.OK for _, level, _ in after_warm_up), after_warm_up
    assert pipe.margin_checks >= 1
    found = pipe.identified
    assert np.abs(found.stiffness_deviation).max() < 0.01
    assert np.abs(found.damping_deviation).max() < 0.1
    assert pipe.running_speed == pytest.approx(ROTOR.omega_nominal, rel=0.005)


def test_without_the_speed_rate_the_same_data_would_read_a_lost_stiffness():
    """The identification on the same hunting data, with the speed's rate (the monitor) and
    without it (the quasi-steady model of before): only the first finds the healthy rotor."""
    batch = hunting_stream(12.0)
    omega_rate = SpeedRate()(batch.stamps, batch.omega)
    with_rate, without = (SlidingWindowIdentifier(ROTOR, 10.0) for _ in range(2))
    args = (batch.stamps, batch.azimuth, batch.omega, batch.q, batch.qd, batch.qdd)
    with_rate.update(*args, omega_rate=omega_rate)
    without.update(*args)
    assert np.abs(with_rate.estimate().stiffness_deviation).max() < 0.01
    assert without.estimate().stiffness_deviation.max() < -0.5


def test_a_speed_held_between_pulses_is_smoothed_before_its_rate_is_taken():
    """A once-per-rev speed (held for 200 samples, its steps the pulse timing's jitter) gives a
    rate near zero at a constant speed, and follows a run-up's rate once the low-pass settles; a
    speed that changes every sample is passed as measured."""
    rng = np.random.default_rng(1)
    fs, n = 1000.0, 20000
    t = np.arange(n) / fs
    held = np.repeat(31.4 + 0.004 * rng.standard_normal(n // 200), 200)
    speed = SpeedForRate(fs)
    rate = SpeedRate()(t, np.concatenate([speed(part) for part in np.split(held, 40)]))
    assert speed.stepped and np.abs(rate[5000:]).max() < 0.01  # rad/s^2; the raw steps' rate is ~4
    ramp = np.repeat(20.0 + 1.5 * t[::200], 200)  # a run-up at 1.5 rad/s^2, held once per rev
    speed = SpeedForRate(fs)
    np.testing.assert_allclose(SpeedRate()(t, speed(ramp))[8000:], 1.5, atol=0.05)
    smooth = 31.4 * (1.0 + 0.01 * np.sin(2.0 * np.pi * 0.3 * t))
    speed = SpeedForRate(fs)
    np.testing.assert_array_equal(speed(smooth), smooth)
    assert not speed.stepped
    # a constant speed that starts a run-up is not held: a lagging low-pass there would put a step
    # of hundreds of rad/s^2 into the rate when it lets go
    runup = np.where(t < 5.0, 22.0, 22.0 + 0.63 * (t - 5.0))
    speed = SpeedForRate(fs)
    passed = np.concatenate([speed(part) for part in np.split(runup, 200)])
    np.testing.assert_array_equal(passed, runup)


def test_the_running_speed_follows_the_stream_after_a_time_reset():
    """The running speed (the margins' speed) is the stream's: after the stamps jump back for good
    (a time reset) it starts again from the new samples, instead of waiting for their stamps to
    pass the old ones."""
    from grstab.pipeline import EventReport
    pipe = MonitorPipeline(ROTOR, MonitorConfig(margin_period_s=0.0, reset_after_samples=50))
    first = hunting_stream(3.0, variation=SpeedVariation())
    pipe.ingest(first)
    assert pipe.running_speed == pytest.approx(ROTOR.omega_nominal)
    slower = hunting_stream(3.0, variation=SpeedVariation())
    slower = SampleBatch(slower.stamps, slower.azimuth, 0.9 * slower.omega, slower.q, slower.qd, slower.qdd)
    reports = pipe.ingest(slower)  # stamps from 0 again: a time reset after 50 samples
    assert any(isinstance(r, EventReport) and r.kind == "time_reset" for r in reports)
    assert pipe.running_speed == pytest.approx(0.9 * ROTOR.omega_nominal, rel=1e-3)
