"""Cramér–Rao bounds (grstab.bound) and the identifier against them over seeds (a short version
of bench/identification.py, whose table is in docs/sensors.md)."""
import dataclasses

import numpy as np
import pytest

from grstab.bound import equation_error_bound, model_bound
from grstab.estimate import ChannelReconstruction
from grstab.identify import SlidingWindowIdentifier
from grstab.pipeline import SampleBatch
from grstab.presets import sanches2013
from grstab.sensors import IDEAL_NOISE_STD, PRESETS
from grstab.simulate import DEFAULT_EXCITATION, RotorSimulator

ROTOR = sanches2013()
DT = 1e-3
SEEDS = range(8)
NOISY_IDEAL = PRESETS["ideal"].with_noise_std({c: 10 * s for c, s in IDEAL_NOISE_STD.items()})


def identify(sensors, seed, prefilter, seconds):
    """Estimates and sigmas (2, N) at the end of a nominal run, and the true motion of the last 10 s."""
    state0 = np.zeros(ROTOR.n_states)
    state0[2] = 0.01
    sim = RotorSimulator(ROTOR, DT, excitation=DEFAULT_EXCITATION, sensors=sensors, seed=seed, initial_state=state0)
    out = sim.step(int(round(seconds / DT)))
    batch = SampleBatch.from_measured(out.time, out.measured_azimuth, out.measured_omega, out.measured)
    reconstruction = ChannelReconstruction(ROTOR, 1.0 / DT, prefilter_always=prefilter,
                                           sensor_delay_s=sensors.anti_alias_delay_s(DT))
    identifier = SlidingWindowIdentifier(ROTOR, 10.0)
    ident = reconstruction.process(batch).identification
    identifier.update(ident.stamps, ident.azimuth, ident.omega, ident.q, ident.qd, ident.qdd)
    est = identifier.estimate().calibrated(reconstruction.variance_factor())  # as the monitor publishes it
    last = slice(-10_000, None)
    return (np.stack([est.stiffness_deviation, est.damping_deviation]),
            np.stack([est.stiffness_std_calibrated, est.damping_std_calibrated]),
            out.azimuth[last], out.state[last], out.acceleration[last], np.stack([est.stiffness_std, est.damping_std]))


@pytest.fixture(scope="module")
def minimal_runs():
    return [identify(PRESETS["minimal"], seed, True, 14.0) for seed in SEEDS]


@pytest.fixture(scope="module")
def measured_runs():
    return [identify(NOISY_IDEAL, seed, False, 10.5) for seed in SEEDS]


def test_model_bound_scales_with_the_lag_angle_noise():
    sim = RotorSimulator(ROTOR, DT, excitation=DEFAULT_EXCITATION, seed=1,
                         initial_state=np.r_[0.0, 0.0, 0.01, np.zeros(ROTOR.n_states - 3)])
    out = sim.step(5000)
    quiet_hub = dataclasses.replace(PRESETS["minimal"].channels["hub_acceleration"], noise_std=0.0, full_scale=0.0)
    model = dataclasses.replace(PRESETS["minimal"], channels={**PRESETS["minimal"].channels, "hub_acceleration": quiet_hub})
    lag = model.channels["lag_angle"]
    louder = dataclasses.replace(model, channels={**model.channels, "lag_angle": dataclasses.replace(
        lag, noise_std=2 * lag.noise_std, full_scale=0.0)})
    quieter = dataclasses.replace(model, channels={**model.channels, "lag_angle": dataclasses.replace(lag, full_scale=0.0)})
    a = model_bound(ROTOR, quieter, DT, out.azimuth, ROTOR.omega_nominal, out.acceleration[:, :2])
    b = model_bound(ROTOR, louder, DT, out.azimuth, ROTOR.omega_nominal, out.acceleration[:, :2])
    assert np.allclose(b.stiffness_std, 2 * a.stiffness_std) and np.allclose(b.damping_std, 2 * a.damping_std)
    # more channels never lose information
    full = model_bound(ROTOR, PRESETS["typical"], DT, out.azimuth, ROTOR.omega_nominal, out.acceleration[:, :2])
    fewer = model_bound(ROTOR, PRESETS["minimal"], DT, out.azimuth, ROTOR.omega_nominal, out.acceleration[:, :2])
    assert np.all(full.damping_std <= fewer.damping_std) and np.all(full.stiffness_std <= fewer.stiffness_std)
    with pytest.raises(ValueError, match="hub accelerations"):
        model_bound(ROTOR, dataclasses.replace(model, channels={**model.channels, "hub_acceleration": dataclasses.replace(
            quiet_hub, present=False)}), DT, out.azimuth, ROTOR.omega_nominal, out.acceleration[:, :2])


def spread_and_coverage(runs, sigma_index=1):
    estimates = np.array([r[0] for r in runs])
    sigmas = np.array([r[sigma_index] for r in runs])
    std = np.sqrt(np.mean(np.var(estimates, axis=0, ddof=1), axis=-1))  # (2,) pooled over blades
    coverage = np.mean(np.abs(estimates) <= sigmas, axis=(0, 2))
    return std, coverage


def test_minimal_sensors_near_the_bound_and_calibrated(minimal_runs):
    """Lag-angle prefilter on minimal sensors: spread within 1.5x of the bound (2x here: 8 seeds
    leave the spread itself uncertain by 25 %). The published sigma (the white-error sigma times
    the design's variance factor) covers the truth about 68 % of the time (32 estimates per
    deviation: 0.45-0.9); the white-error sigma alone would cover it nearly always."""
    std, coverage = spread_and_coverage(minimal_runs)
    _, white_coverage = spread_and_coverage(minimal_runs, sigma_index=5)
    bounds = [model_bound(ROTOR, PRESETS["minimal"], DT, r[2], ROTOR.omega_nominal, r[4][:, :2]) for r in minimal_runs]
    crb = np.sqrt([np.mean([b.stiffness_std**2 for b in bounds]), np.mean([b.damping_std**2 for b in bounds])])
    print(f"minimal: std {std} CRB {crb} ratio {std / crb} coverage {coverage} (white sigma: {white_coverage})")
    assert np.all(std / crb < 2.0) and np.all(std / crb > 0.6)
    assert np.all((coverage > 0.45) & (coverage < 0.9)), coverage
    assert np.all(white_coverage > 0.9)


def test_measured_channels_calibrated_and_at_the_regression_bound(measured_runs):
    """All channels measured (ideal sensors, 10x their noise): the identifier's sigma covers the
    truth about 68 % of the time, and its spread is near the bound of its regression."""
    std, coverage = spread_and_coverage(measured_runs)
    bounds = [equation_error_bound(ROTOR, NOISY_IDEAL, r[3], ROTOR.omega_nominal) for r in measured_runs]
    crb = np.sqrt([np.mean([b.stiffness_std**2 for b in bounds]), np.mean([b.damping_std**2 for b in bounds])])
    print(f"measured: std {std} CRB {crb} ratio {std / crb} coverage {coverage}")
    assert np.all((coverage > 0.45) & (coverage < 0.9))
    assert std[1] / crb[1] < 2.0
