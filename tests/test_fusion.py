"""Measured lag rates and accelerations fused into the lag angle (grstab.estimate.LagAngleFusion):
exact on true signals, weights from the channels' own noise, a disagreeing channel left out, and
the fused angle quieter near the lag frequency by the factor the noise levels predict."""
import math

import numpy as np
from scipy import signal

from grstab.estimate import ChannelReconstruction, LagAngleFusion
from grstab.presets import sanches2013
from grstab.sensors import PRESETS, monitor_settings
from grstab.simulate import DEFAULT_EXCITATION, RotorSimulator
from grstab.pipeline import SampleBatch

FS = 1000.0
OMEGA_F = 11.0  # rad/s
ZETA_F = 0.2
SETTLE = 4000
N = 2


def motion(seconds=40.0, seed=0):
    """A narrow-band random lag motion near OMEGA_F and its exact derivatives (m, N) each: the
    response of a lightly damped oscillator to a random force below 20 Hz (as the simulator's;
    white kicks would put motion into the noise band), stepped exactly (the rate and acceleration
    are the oscillator's, not differenced)."""
    rng = np.random.default_rng(seed)
    m = int(seconds * FS)
    zeta = 0.05
    system = signal.StateSpace([[0.0, 1.0], [-OMEGA_F**2, -2 * zeta * OMEGA_F]], [[0.0], [1.0]],
                               [[1.0, 0.0], [0.0, 1.0], [-OMEGA_F**2, -2 * zeta * OMEGA_F]], [[0.0], [0.0], [1.0]])
    force = signal.sosfilt(signal.butter(4, 20.0, fs=FS, output="sos"), rng.standard_normal((m, N)), axis=0) * 2.0
    t = np.arange(m) / FS
    outputs = [signal.lsim(system, force[:, k], t)[1] for k in range(N)]  # exact for a force linear between samples
    angle, rate, acc = (np.column_stack([o[:, j] for o in outputs]) for j in range(3))
    return angle, rate, acc


def band(x):
    """Band-limited near OMEGA_F (what the identification sees), after the settling."""
    sos = signal.zpk2sos(*signal.bilinear_zpk([0.0], np.roots([1, 2 * 0.1 * OMEGA_F, OMEGA_F**2]), 0.2 * OMEGA_F, FS))
    return signal.sosfilt(sos, x, axis=0)[SETTLE:]


def test_fused_angle_of_true_signals_is_the_angle():
    angle, rate, acc = motion()
    fusion = LagAngleFusion(OMEGA_F, ZETA_F, FS, N, SETTLE)
    rng = np.random.default_rng(1)
    noisy_weights_angle = angle + 1e-5 * rng.standard_normal(angle.shape)  # some noise, so the weights are set
    fusion.fuse(noisy_weights_angle, {"lag_rate": rate + 1e-4 * rng.standard_normal(angle.shape),
                                      "lag_acceleration": acc + 1e-3 * rng.standard_normal(angle.shape)}, 0)
    assert all(w.min() > 0.05 for w in fusion.weights.values()), fusion.weights
    # with those weights frozen, true channels give the true angle: the differences hold no signal
    fused = fusion.fuse(angle, {"lag_rate": rate, "lag_acceleration": acc}, len(angle))
    err = np.abs(fused - angle)[SETTLE:].max()
    assert err < 2e-4 * np.abs(angle).max(), err


def test_weights_follow_the_noise_and_the_fused_angle_is_quieter():
    angle, rate, acc = motion(seed=2)
    rng = np.random.default_rng(3)
    sigma_angle, sigma_rate = 3e-4, 2e-3  # the rate's noise near OMEGA_F: 2e-3 / 11 = 1.8e-4 rad of angle
    noise_angle = sigma_angle * rng.standard_normal(angle.shape)
    noise_rate = sigma_rate * rng.standard_normal(angle.shape)
    fusion = LagAngleFusion(OMEGA_F, ZETA_F, FS, N, SETTLE)
    fused = fusion.fuse(angle + noise_angle, {"lag_rate": rate + noise_rate + 1e-3}, 0)  # the bias does no harm
    equivalent = sigma_rate / OMEGA_F
    expected = sigma_angle**2 / (sigma_angle**2 + equivalent**2)
    assert np.allclose(fusion.weights["lag_rate"], expected, rtol=0.1), (fusion.weights, expected)
    assert not fusion.weights["lag_acceleration"].any()
    ratio = band(fused - angle).std(axis=0) / band(noise_angle).std(axis=0)
    # predicted from the frequency responses: the noise (1 - k B) n_angle + k (B / s) n_rate seen
    # through the band, against n_angle through it (at OMEGA_F alone it would be sqrt(1 - k))
    k = float(np.mean(fusion.weights["lag_rate"]))
    w = np.linspace(1e-3, math.pi, 20000)
    poles = np.roots([1.0, 2 * ZETA_F * OMEGA_F, OMEGA_F**2])
    b_angle = signal.freqz_zpk(*signal.bilinear_zpk([0.0], poles, 2 * ZETA_F * OMEGA_F, FS), worN=w)[1]
    b_rate = signal.freqz_zpk(*signal.bilinear_zpk([], poles, 2 * ZETA_F * OMEGA_F, FS), worN=w)[1]
    seen = np.abs(signal.freqz_zpk(*signal.bilinear_zpk([0.0], np.roots([1, 0.2 * OMEGA_F, OMEGA_F**2]),
                                                         0.2 * OMEGA_F, FS), worN=w)[1]) ** 2
    fused_power = np.abs(1 - k * b_angle) ** 2 * sigma_angle**2 + k**2 * np.abs(b_rate) ** 2 * sigma_rate**2
    predicted = math.sqrt(np.sum(seen * fused_power) / np.sum(seen * sigma_angle**2))
    assert predicted < 0.8  # the rate is worth having here
    assert np.allclose(ratio, predicted, rtol=0.1), (ratio, predicted)


def test_a_stuck_rate_sensor_is_not_fused():
    angle, rate, _ = motion(seed=4)
    rng = np.random.default_rng(5)
    fusion = LagAngleFusion(OMEGA_F, ZETA_F, FS, N, SETTLE)
    stuck = rate.copy()
    stuck[:, 1] = rate[0, 1]  # blade 2's sensor holds its first value: no noise at all, and no motion
    fused = fusion.fuse(angle + 3e-4 * rng.standard_normal(angle.shape),
                        {"lag_rate": stuck + 2e-3 * rng.standard_normal(angle.shape) * [1, 0]}, 0)
    assert fusion.weights["lag_rate"][0] > 0.3 and fusion.weights["lag_rate"][1] == 0.0, fusion.weights
    assert np.isfinite(fused).all()


def test_typical_sensors_fuse_the_rate_in_the_monitor():
    """On the ``typical`` preset (rate and acceleration measured, with bias, noise and the
    anti-alias filter) both channels are fused on every blade and the diagnostics say so."""
    rotor = sanches2013()
    sim = RotorSimulator(rotor, 1.0 / FS, excitation=DEFAULT_EXCITATION, sensors="typical", seed=2)
    out = sim.step(9000)
    batch = SampleBatch.from_measured(out.time, out.measured_azimuth, out.measured_omega, out.measured)
    settings = monitor_settings("typical")
    reconstruction = ChannelReconstruction(rotor, FS, prefilter_always=settings["id_input"] == "lag_angle",
                                           sensor_delay_s=settings["sensor_delay_s"])
    reconstruction.process(batch)
    rate, acc = reconstruction.fusion.weights["lag_rate"], reconstruction.fusion.weights["lag_acceleration"]
    # the figures of docs/sensors.md: 0.02 deg angle, 4e-3 rad/s rate, 0.1 rad/s^2 acceleration noise
    channels = PRESETS["typical"].channels
    omega_f = reconstruction.design.omega_f
    precisions = np.array([1.0 / channels["lag_angle"].noise_std**2,
                           omega_f**2 / channels["lag_rate"].noise_std**2,
                           omega_f**4 / channels["lag_acceleration"].noise_std**2])
    expected = precisions[1:] / precisions.sum()
    print(f"typical fusion weights: lag_rate {np.round(rate, 3)}, lag_acceleration {np.round(acc, 3)}; "
          f"from the preset's noise figures {np.round(expected, 3)}")
    assert np.allclose(rate, expected[0], rtol=0.2) and np.allclose(acc, expected[1], rtol=0.3), (rate, acc, expected)
    estimated = reconstruction.channels()["channels_estimated"]
    assert "fused with lag_rate" in estimated and "fused with lag_acceleration" in estimated, estimated


def test_the_weights_follow_a_sensor_whose_noise_grows_during_the_run():
    """The statistics forget (FUSION_MEMORY_S): after 200 s of a good rate sensor, blade 1's gets
    10x noisier; 30 s later its weight is near its new optimum (statistics kept since the start
    would still give it about 0.16). Blade 2's is unchanged."""
    angle, rate, _ = motion(seconds=230.0, seed=6)
    rng = np.random.default_rng(7)
    sigma_angle, sigma_rate = 3e-4, 2e-3
    measured_angle = angle + sigma_angle * rng.standard_normal(angle.shape)
    noise = sigma_rate * rng.standard_normal(angle.shape)
    noise[int(200 * FS):, 0] *= 10.0
    fusion = LagAngleFusion(OMEGA_F, ZETA_F, FS, N, SETTLE)
    for start in range(0, len(angle), 100):  # the monitor's 0.1 s input period
        chunk = slice(start, start + 100)
        fusion.fuse(measured_angle[chunk], {"lag_rate": rate[chunk] + noise[chunk]}, start)
    optimum = [sigma_angle**2 / (sigma_angle**2 + (s / OMEGA_F) ** 2) for s in (10 * sigma_rate, sigma_rate)]
    weights = fusion.weights["lag_rate"]
    assert 0.0 < weights[0] < 2.0 * optimum[0], (weights, optimum)
    assert np.isclose(weights[1], optimum[1], rtol=0.1), (weights, optimum)
