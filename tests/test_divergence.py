"""The measured-growth monitor on analytic lag motions (no model, no ROS): diverging, held, released."""
import math

import numpy as np
import pytest

from grstab.divergence import GrowthMonitor

FS = 1000.0


def motion(amplitude_of_t, seconds, t0=0.0, hz=3.0):
    """Four blades' lag angles, a sine of ``hz`` whose amplitude is ``amplitude_of_t(t)`` (rad)."""
    t = t0 + np.arange(int(round(seconds * FS))) / FS
    phase = np.arange(4) * math.pi / 2
    return t, amplitude_of_t(t)[:, None] * np.sin(2 * math.pi * hz * t[:, None] + phase)


def run(monitor, amplitude_of_t, seconds, t0=0.0):
    """Feed in 0.1 s chunks; the estimate after each chunk, with its time."""
    out = []
    t, q = motion(amplitude_of_t, seconds, t0)
    for lo in range(0, t.size, 100):
        monitor.update(t[lo:lo + 100], q[lo:lo + 100])
        out.append((t[min(lo + 99, t.size - 1)], monitor.estimate()))
    return out


def saturating(t, start=1e-3, rate=0.5, grow_at=10.0, level=0.2):
    """Constant, then exponential growth at ``rate`` (1/s) from ``grow_at`` until it reaches ``level``."""
    return np.minimum(start * np.exp(rate * np.maximum(t - grow_at, 0.0)), level)


def test_growth_that_saturates_reads_diverging_then_held_at_its_ratio():
    """1 mrad grows at 0.5 1/s to 0.2 rad (a factor 200, reached 10.6 s after the growth starts)
    and stays there: diverging while it grows, then held with the amplitude ratio, for as long as
    it stays up."""
    monitor = GrowthMonitor()
    estimates = run(monitor, saturating, 40.0)
    diverging = [t for t, g in estimates if g is not None and g.diverging]
    held = [(t, g) for t, g in estimates if g is not None and g.held]
    assert diverging and 15.0 < diverging[0] < 21.0  # a clean exponential over a full 8 s fit
    assert held and held[0][0] > diverging[-1]
    assert all(not g.diverging for _, g in held)
    assert estimates[-1][1].held  # 19 s after the plateau began: still held
    # the level the growth started from is the lowest block of the diverging fits: 1 mrad
    assert estimates[-1][1].held_ratio == pytest.approx(200.0, rel=0.15)


def test_held_motion_is_released_when_it_decays_back():
    monitor = GrowthMonitor()
    run(monitor, saturating, 30.0)
    assert monitor.estimate().held
    decay = lambda t: 0.2 * np.exp(-2.0 * (t - 30.0)) + 1e-3  # noqa: E731  (a damped rotor's motion)
    after = run(monitor, decay, 10.0, t0=30.0)
    assert not after[-1][1].held and math.isnan(after[-1][1].held_ratio)


def test_a_kick_that_decays_and_steady_motion_are_never_held():
    monitor = GrowthMonitor()
    kicked = run(monitor, lambda t: 0.05 * np.exp(-0.5 * t) + 1e-3, 30.0)
    assert not any(g.held or g.diverging for _, g in kicked if g is not None)


def test_a_reset_forgets_the_growth():
    monitor = GrowthMonitor()
    run(monitor, saturating, 30.0)
    monitor.reset()
    assert monitor.estimate() is None
    after = run(monitor, lambda t: np.full(t.shape, 0.2), 10.0, t0=30.0)
    assert not after[-1][1].held


def test_held_motion_at_a_sensors_full_scale_is_clipped_and_a_sampled_sine_is_not():
    """The same growth read by a sensor of 0.1 rad full scale (16 bits): held and clipped; read in
    full (quantised alike, 0.2 rad peak inside a 0.3 rad range): held, not clipped."""
    def quantised(full_scale):
        lsb = 2 * full_scale / 65536
        return lambda t, q: np.clip(np.round(q / lsb) * lsb, -full_scale, full_scale)

    for full_scale, clipped in ((0.1, True), (0.3, False)):
        monitor = GrowthMonitor()
        t, q = motion(saturating, 40.0)
        q = quantised(full_scale)(t, q)
        for lo in range(0, t.size, 100):
            monitor.update(t[lo:lo + 100], q[lo:lo + 100])
        growth = monitor.estimate()
        assert growth.held and growth.clipped == clipped
