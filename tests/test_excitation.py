"""Excitation generator and measurement noise: streaming, seeding, level, band limit, kicks."""
import numpy as np
import pytest
from scipy import signal

from grstab.excitation import ExcitationError, ExcitationSettings, HubExcitation, MeasurementNoise, lowpass_sos

DT = 1e-3


def test_streaming_equals_one_block_and_seed_repeats():
    settings = ExcitationSettings(force_std=100.0, cutoff_hz=15.0, kick_amplitude=50.0, kick_period=0.3)
    a, b = HubExcitation(DT, settings, seed=7), HubExcitation(DT, settings, seed=7)
    streamed = np.concatenate([a.next(123), a.next(1), a.next(876)])
    assert np.array_equal(streamed, b.next(1000))
    assert a.time == pytest.approx(1.0)
    assert not np.allclose(HubExcitation(DT, settings, seed=8).next(1000), streamed)


@pytest.mark.parametrize("cutoff_hz, order", [(20.0, 4), (5.0, 6), (20.0, 8), (499.0, 10), (1.0, 10), (0.1, 4), (499.0, 1)])
def test_white_noise_gain_matches_impulse_response_energy(cutoff_hz, order):
    """Every order and cutoff the parameters allow (a state-space Lyapunov gain of the whole filter
    was 16x too small at order 6, 5 Hz, and 3e5x too large at order 10 near Nyquist)."""
    sos, gain = lowpass_sos(cutoff_hz, 1000.0, order)
    impulse = np.zeros(int(100 * 1000.0 / cutoff_hz) + 20000)  # ~100 time constants of the slowest pole
    impulse[0] = 1.0
    assert gain == pytest.approx(np.sqrt(np.sum(signal.sosfilt(sos, impulse) ** 2)), rel=1e-4)


@pytest.mark.parametrize("cutoff_hz", [1e-300, 1e-30])
def test_a_cutoff_without_a_usable_filter_is_a_clear_error(cutoff_hz):
    with pytest.raises(ExcitationError, match="cutoff_hz"):
        ExcitationSettings(cutoff_hz=cutoff_hz, filter_order=10).validate(1000.0)


def test_random_force_level_and_band_limit():
    fs, cutoff = 1000.0, 20.0
    force = HubExcitation(1 / fs, ExcitationSettings(force_std=250.0, cutoff_hz=cutoff), seed=1).next(200_000)[2000:]
    assert np.std(force, axis=0) == pytest.approx([250.0, 250.0], rel=0.05)
    assert abs(np.corrcoef(force.T)[0, 1]) < 0.05  # independent axes
    f, psd = signal.welch(force[:, 0], fs=fs, nperseg=4096)
    passband = psd[(f > 1.0) & (f < cutoff / 2)].mean()
    assert psd[(f > 3 * cutoff) & (f < 4 * cutoff)].mean() < 1e-3 * passband
    # -3 dB at the cutoff (power ratio 1/2), from the PSD around it
    assert psd[np.argmin(abs(f - cutoff))] / passband == pytest.approx(0.5, rel=0.25)


def test_kicks_period_duration_direction():
    settings = ExcitationSettings(kick_amplitude=100.0, kick_period=0.5, kick_duration=0.02, kick_direction=0.3)
    force = HubExcitation(DT, settings).next(1600)
    on = np.flatnonzero(np.hypot(force[:, 0], force[:, 1]) > 0)
    expected = np.concatenate([np.arange(500, 520), np.arange(1000, 1020), np.arange(1500, 1520)])
    assert np.array_equal(on, expected)
    assert np.allclose(force[on], 100.0 * np.array([np.cos(0.3), np.sin(0.3)]))


def test_live_changes():
    base = ExcitationSettings(force_std=1.0, cutoff_hz=30.0)
    a, b = HubExcitation(DT, base, seed=3), HubExcitation(DT, base, seed=3)
    a.next(100), b.next(100)
    a.update(force_std=2.0)  # rescales, keeps the filter state
    assert np.allclose(a.next(50), 2.0 * b.next(50))
    a.update(cutoff_hz=10.0)
    assert a.settings.cutoff_hz == 10.0 and a.settings.force_std == 2.0
    assert not np.allclose(a.next(50), 2.0 * b.next(50))


@pytest.mark.parametrize("change, match", [
    (dict(cutoff_hz=600.0), "cutoff_hz: must be in \\(0, 500\\) Hz"),
    (dict(force_std=-1.0), "force_std"),
    (dict(kick_duration=2.0, kick_period=1.0), "kick_duration"),
    (dict(kick_period=0.0), "kick_period: must be positive"),
    (dict(force_std=np.nan), "force_std"),
])
def test_invalid_settings_rejected_and_old_kept(change, match):
    exc = HubExcitation(DT, ExcitationSettings(force_std=1.0))
    with pytest.raises(ExcitationError, match=match):
        exc.update(**change)
    assert exc.settings == ExcitationSettings(force_std=1.0)


def test_measurement_noise_per_channel():
    noise = MeasurementNoise([0.0, 1e-3, 2.0], seed=5)
    x = noise.next(100_000)
    assert x.shape == (100_000, 3)
    assert np.all(x[:, 0] == 0.0)
    assert np.std(x[:, 1:], axis=0) == pytest.approx([1e-3, 2.0], rel=0.02)
    assert abs(np.mean(x[:, 2])) < 0.02
    assert np.array_equal(MeasurementNoise([0.0, 1e-3, 2.0], seed=5).next(10), x[:10])
    with pytest.raises(ExcitationError, match="expected shape"):
        noise.set_std([1.0, 2.0])
    with pytest.raises(ExcitationError, match="non-negative"):
        noise.set_std([1.0, -2.0, 0.0])
