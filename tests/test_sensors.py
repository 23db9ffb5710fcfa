"""Sensor presets and faults (grstab.sensors) statistically as specified, and in the simulator."""
import math

import numpy as np
import pytest
from scipy import signal

from grstab.presets import sanches2013
from grstab.sensors import (CHANNELS, PRESETS, ChannelSensor, SensorError, SensorFaults, SensorModel, SensorStage,
                            channel_slices, preset)
from grstab.simulate import DEFAULT_NOISE_STD, RotorSimulator

N_BLADES, DT = 4, 1e-3
WIDTH = 3 * (N_BLADES + 2)
SLICES = channel_slices(N_BLADES)


def measure_zeros(model, m=40_000, seed=3, faults=SensorFaults(), omega=10 * math.pi):
    """The sensors' output for a rotor at rest (true values 0) turning at ``omega``."""
    stage = SensorStage(model, N_BLADES, DT, seed=seed, faults=faults)
    t = DT * np.arange(m)
    return stage, stage.measure(np.zeros((m, WIDTH)), omega * t + 0.3, np.full(m, omega))


def aa_power_gain(model):
    """Fraction of white-noise power the anti-alias filter passes (its impulse response energy)."""
    sos = signal.butter(model.anti_alias_order, model.anti_alias_hz, fs=1.0 / DT, output="sos")
    impulse = signal.sosfilt(sos, np.r_[1.0, np.zeros(20_000)])
    return float(np.sum(impulse**2))


def test_ideal_is_white_noise_of_the_historic_defaults():
    _, out = measure_zeros(preset("ideal"))
    for channel, where in SLICES.items():
        std = out.values[:, where].std(axis=0)
        assert np.allclose(std, DEFAULT_NOISE_STD[channel], rtol=0.03), channel
        assert np.allclose(out.values[:, where].mean(axis=0), 0.0, atol=4 * DEFAULT_NOISE_STD[channel] / 200)


@pytest.mark.parametrize("name", ["typical", "minimal"])
def test_realistic_presets_noise_bias_quantisation(name):
    model = preset(name)
    _, out = measure_zeros(model)
    gain = aa_power_gain(model)
    for channel in CHANNELS:
        x = out.values[:, SLICES[channel]]
        sensor = model.channels[channel]
        if not sensor.present:
            assert np.all(np.isnan(x)), f"{channel}: absent, so NaN (never zero)"
            continue
        assert channel in out.present
        steady = x[1000:]
        expected = sensor.noise_std * math.sqrt(gain)
        # bias: constant per element (plus its slow walk), the spread about it is the filtered noise
        detrended = steady - steady.mean(axis=0)
        assert np.allclose(detrended.std(axis=0), expected, rtol=0.1), channel
        mean_noise = 5 * expected / math.sqrt(steady.shape[0] / 20)  # the filtered noise's own mean, generously
        assert np.all(np.abs(steady.mean(axis=0)) < 5 * sensor.bias_std + mean_noise), channel
        steps = steady / sensor.quantum
        assert np.allclose(steps, np.round(steps), atol=1e-6), f"{channel}: on the ADC grid"
    assert set(out.present) == {c for c in CHANNELS if model.channels[c].present}
    if name == "minimal":
        assert set(out.present) == {"lag_angle", "hub_acceleration"}


def test_lag_angle_noise_figure_of_typical():
    """0.02 deg rms before the anti-alias filter (docs/sensors.md), 16 bits over +-15 deg."""
    lag = PRESETS["typical"].channels["lag_angle"]
    assert lag.noise_std == pytest.approx(math.radians(0.02))
    assert lag.quantum == pytest.approx(2 * math.radians(15.0) / 2**16)


def test_biases_spread_as_specified_over_seeds():
    model = SensorModel("bias", {c: ChannelSensor(bias_std=0.5 if c == "lag_angle" else 0.0) for c in CHANNELS})
    biases = np.concatenate([measure_zeros(model, m=10, seed=s)[1].values[0, SLICES["lag_angle"]] for s in range(200)])
    assert biases.std() == pytest.approx(0.5, rel=0.1)
    assert abs(biases.mean()) < 0.1


def test_bias_random_walk_grows_with_sqrt_time():
    model = SensorModel("walk", {c: ChannelSensor(bias_walk_std=0.01 if c == "hub_acceleration" else 0.0)
                                 for c in CHANNELS})
    ends = np.concatenate([measure_zeros(model, m=4000, seed=s)[1].values[-1, SLICES["hub_acceleration"]]
                           for s in range(150)])
    assert ends.std() == pytest.approx(0.01 * math.sqrt(4000 * DT), rel=0.15)


def test_azimuth_pulse_jitter():
    """Speed 2 pi / pulse interval: std Omega^2 sqrt(2) sigma_j / (2 pi); azimuth within a few Omega sigma_j."""
    model = preset("typical")
    omega = 10 * math.pi
    _, out = measure_zeros(model, m=60_000, omega=omega)
    sigma_j = model.azimuth_jitter_s
    per_rev = out.omega[::int(round(2 * math.pi / omega / DT))]
    assert per_rev.std() == pytest.approx(omega**2 * math.sqrt(2) * sigma_j / (2 * math.pi), rel=0.2)
    truth = np.mod(omega * DT * np.arange(60_000) + 0.3, 2 * math.pi)
    error = np.angle(np.exp(1j * (out.azimuth - truth)))
    assert np.all((out.azimuth >= 0.0) & (out.azimuth < 2 * math.pi))
    assert 0.3 * omega * sigma_j < error.std() < 3 * omega * sigma_j


def test_faults_stuck_dropped_bias_drift_switch_on_live():
    model = preset("ideal")
    stage = SensorStage(model, N_BLADES, DT, seed=1)
    truth = np.ones((500, WIDTH))
    psi, omega = np.linspace(0.0, 1.0, 500), np.full(500, 10 * math.pi)
    before = stage.measure(truth, psi, omega)
    assert before.present == CHANNELS
    faults = SensorFaults.parse(stuck=["lag_angle/2"], dropped=["lag_rate"], bias_drift=["hub_acceleration/1:0.5"],
                                n_blades=N_BLADES)
    stage.configure(faults=faults)
    after = stage.measure(truth + np.arange(500)[:, None], psi, omega)
    stuck = after.values[:, SLICES["lag_angle"].start + 1]
    assert np.all(stuck == stuck[0]) and abs(stuck[0] - 1.0) < 1e-3
    assert np.all(np.isnan(after.values[:, SLICES["lag_rate"]])) and "lag_rate" not in after.present
    hub_x = after.values[:, SLICES["hub_acceleration"].start] - (1.0 + np.arange(500))
    slope = np.polyfit(DT * np.arange(500), hub_x, 1)[0]
    assert slope == pytest.approx(0.5, rel=0.02)
    stage.configure(faults=SensorFaults())
    cleared = stage.measure(truth, psi, omega)
    assert cleared.present == CHANNELS
    assert np.allclose(cleared.values, 1.0, atol=0.1), "faults off: drifted bias and stuck value gone"


@pytest.mark.parametrize("kwargs, match", [
    (dict(stuck=["lag"]), "unknown channel"),
    (dict(stuck=["lag_angle/5"]), "index must be 1..4"),
    (dict(dropped=["lag_angle/1"]), "whole channel"),
    (dict(bias_drift=["lag_angle"]), "rate"),
    (dict(bias_drift=["lag_angle:x"]), "rate"),
])
def test_fault_strings_are_checked(kwargs, match):
    with pytest.raises(SensorError, match=match):
        SensorFaults.parse(n_blades=N_BLADES, **kwargs)


def test_unknown_preset_and_invalid_figures():
    with pytest.raises(SensorError, match="unknown preset"):
        preset("perfect")
    with pytest.raises(SensorError, match="noise_std"):
        ChannelSensor(noise_std=-1.0)


def test_simulator_with_minimal_sensors():
    rotor = sanches2013()
    sim = RotorSimulator(rotor, DT, sensors="minimal", seed=2)
    out = sim.step(300)
    assert out.present == ("lag_angle", "hub_acceleration")
    assert np.all(np.isnan(out.channel("lag_rate"))) and np.all(np.isfinite(out.channel("lag_angle")))
    assert np.all((out.measured_azimuth >= 0) & (out.measured_azimuth < 2 * math.pi))
    with pytest.raises(ValueError, match="not both"):
        RotorSimulator(rotor, DT, sensors="minimal", noise_std={"lag_angle": 1e-5})
