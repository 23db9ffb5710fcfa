"""Online identification of blade hinge properties against the simulator's truth (no ROS)."""
import numpy as np
import pytest

from grstab.aging import Constant, parse_profile
from grstab.excitation import ExcitationSettings
from grstab.identify import BladeEquations, SlidingWindowIdentifier
from grstab.model import jacobian
from grstab.presets import hammond1974, sanches2013
from grstab.simulate import RotorSimulator

NOISE = {"lag_angle": 1e-5, "lag_rate": 1e-4, "lag_acceleration": 1e-2,
         "hub_displacement": 1e-6, "hub_velocity": 1e-5, "hub_acceleration": 1e-3}


def simulate(rotor, seconds, dk=(0.0,), dc=(0.0,), noise=NOISE, force_std=2000.0, seed=3):
    n = rotor.n_blades
    profiles = lambda values: [v if hasattr(v, "value") else Constant(v) for v in np.broadcast_to(values, (n,))]
    sim = RotorSimulator(rotor, 1e-3, stiffness_aging=profiles(dk), damping_aging=profiles(dc),
                         excitation=ExcitationSettings(force_std=force_std), noise_std=noise, seed=seed)
    return sim.step(int(round(seconds / 1e-3)))


def identify(rotor, samples, window_s, chunk=100, **kwargs):
    ident = SlidingWindowIdentifier(rotor, window_s, **kwargs)
    n = rotor.n_dof
    for lo in range(0, samples.time.size, chunk):
        s = slice(lo, lo + chunk)
        m = samples.measured[s]
        ident.update(samples.time[s], samples.azimuth[s], samples.omega[s], m[:, :n], m[:, n:2 * n], m[:, 2 * n:])
    return ident.estimate()


def test_regression_is_exact_for_the_aged_rotor_on_noise_free_data():
    """phi . theta = y must hold for the true deviations: the regression and the simulator's
    model (an independent code path, AgedDynamics) agree to rounding."""
    rotor = sanches2013()
    theta = np.array([[0.1, -0.2, 0.0], [0.0, 0.0, 0.0], [-0.05, -1.0, 0.0], [0.3, 0.5, 0.0]])
    samples = simulate(rotor, 1.0, dk=theta[:, 0], dc=theta[:, 1], noise={})
    n = rotor.n_dof
    m = samples.measured
    phi, y = BladeEquations.of(rotor).regression(samples.azimuth, samples.omega, m[:, :n], m[:, n:2 * n], m[:, 2 * n:])
    lhs = np.einsum("mki,ki->mk", phi, theta)
    assert np.max(np.abs(lhs - y)) < 1e-9 * np.max(np.abs(y))


def test_saturated_regression_is_exact_for_scaled_c_l_and_chi_bar():
    rotor = hammond1974().with_damper("saturated", cl_ratio=0.5)
    dc = np.array([0.0, -0.3, 0.2, 0.0])
    samples = simulate(rotor, 1.0, dc=dc, noise={}, force_std=20000.0)
    n = rotor.n_dof
    m = samples.measured
    phi, y = BladeEquations.of(rotor).regression(samples.azimuth, samples.omega, m[:, :n], m[:, n:2 * n], m[:, 2 * n:])
    theta = np.stack([np.zeros(4), dc, dc], axis=1)  # aging scales C_L and chi_bar alike
    assert np.max(np.abs(np.einsum("mki,ki->mk", phi, theta) - y)) < 1e-9 * np.max(np.abs(y))


def test_dissimilar_aging_identified_within_uncertainty():
    rotor = sanches2013()
    dk, dc = np.array([0.08, 0.0, -0.05, 0.0]), np.array([0.0, -0.4, 0.0, -1.0])
    result = identify(rotor, simulate(rotor, 6.0, dk, dc), window_s=5.0)
    for est, std, true in ((result.stiffness_deviation, result.stiffness_std, dk),
                           (result.damping_deviation, result.damping_std, dc)):
        assert np.all(std > 0) and np.all(std < 0.02)
        # errors-in-variables bias is below 1 % at this noise: allow 5 sigma + 1 %
        assert np.all(np.abs(est - true) < 5 * std + 0.01), (est, true, std)
    assert result.sample_count == pytest.approx(5000, abs=300)
    assert result.window_s == pytest.approx(5.0, abs=0.3)
    # the model takes the significant deviations (blades 1 and 3), the nominal elsewhere
    significant = np.abs(result.stiffness_deviation) > 3.0 * result.stiffness_std
    np.testing.assert_array_equal(significant, [True, False, True, False])
    np.testing.assert_allclose(result.rotor.lag_stiffness,
                               rotor.lag_stiffness * (1 + np.where(significant, result.stiffness_deviation, 0.0)))


def test_window_forgets_data_before_a_step():
    rotor = sanches2013()
    step = parse_profile("step:t=2,value=-0.6")
    samples = simulate(rotor, 6.0, dc=[0.0, step, 0.0, 0.0])
    result = identify(rotor, samples, window_s=3.0)
    assert result.damping_deviation[1] == pytest.approx(-0.6, abs=0.03)
    assert np.all(np.abs(result.damping_deviation[[0, 2, 3]]) < 0.03)


def test_saturated_damper_c_l_and_chi_bar_identified():
    rotor = hammond1974().with_damper("saturated", cl_ratio=0.5)
    dc = np.array([0.0, -0.3, 0.0, 0.0])
    result = identify(rotor, simulate(rotor, 6.0, dc=dc, force_std=20000.0, noise={"lag_acceleration": 1e-3}),
                      window_s=5.0)
    assert np.all(np.abs(result.damping_deviation - dc) < 0.03), result.damping_deviation
    assert np.all(np.abs(result.chi_bar_deviation - dc) < 0.05), result.chi_bar_deviation
    # hammond1974 has no lag spring: nothing to identify, the prior is reported
    assert np.all(result.stiffness_deviation == 0.0) and np.all(result.stiffness_std == 1.0)


def test_zero_c_l_reports_the_chi_bar_deviation():
    rotor = hammond1974().with_damper("saturated", cl_ratio=0.0)
    dc = np.array([0.0, 0.0, -0.5, 0.0])
    result = identify(rotor, simulate(rotor, 4.0, dc=dc, force_std=20000.0, noise={}), window_s=3.0)
    np.testing.assert_allclose(result.damping_deviation, dc, atol=1e-6)
    np.testing.assert_array_equal(result.damping_deviation, result.chi_bar_deviation)


def test_noise_only_is_no_false_alarm():
    """The motion has decayed to rest and only sensor noise is left: least squares would read
    dC -> -1 (errors in variables); the instrumental variables read nothing significant."""
    rotor = sanches2013()
    result = identify(rotor, simulate(rotor, 4.0, force_std=0.0), window_s=3.0)
    for dev, std in ((result.stiffness_deviation, result.stiffness_std),
                     (result.damping_deviation, result.damping_std)):
        assert np.all(np.abs(dev) < 3 * std), (dev, std)
        assert np.all(std > 0.2)  # and says that it does not know


def test_chunking_does_not_change_the_estimate():
    rotor = sanches2013()
    samples = simulate(rotor, 2.0, dk=[0.1, 0, 0, 0])
    whole = identify(rotor, samples, window_s=3.0, chunk=2000)
    pieces = identify(rotor, samples, window_s=3.0, chunk=37)
    np.testing.assert_allclose(pieces.stiffness_deviation, whole.stiffness_deviation, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(pieces.damping_std, whole.damping_std, rtol=1e-9)


def test_no_excitation_gives_the_prior():
    rotor = sanches2013()
    result = identify(rotor, simulate(rotor, 1.0, force_std=0.0, noise={}), window_s=1.0, prior_std=0.7)
    np.testing.assert_array_equal(result.stiffness_deviation, 0.0)
    np.testing.assert_array_equal(result.damping_std, 0.7)


def test_empty_identifier_and_reset():
    rotor = sanches2013()
    ident = SlidingWindowIdentifier(rotor, 2.0)
    empty = ident.estimate()
    assert empty.sample_count == 0 and np.all(empty.stiffness_std == 1.0)
    samples = simulate(rotor, 0.5)
    n = rotor.n_dof
    m = samples.measured
    ident.update(samples.time, samples.azimuth, samples.omega, m[:, :n], m[:, n:2 * n], m[:, 2 * n:])
    assert ident.sample_count == 500 - ident.delay  # the first samples only prime the instruments
    ident.break_continuity()
    again = simulate(rotor, 0.5, seed=4)
    ident.update(again.time + 1.0, again.azimuth, again.omega, *np.split(again.measured, 3, axis=1))
    assert ident.sample_count == 2 * (500 - ident.delay)
    ident.reset()
    assert ident.estimate().sample_count == 0


@pytest.mark.parametrize("field, value", [("window_s", 0.0), ("prior_std", -1.0)])
def test_invalid_settings_named(field, value):
    with pytest.raises(ValueError, match=field):
        SlidingWindowIdentifier(sanches2013(), **{"window_s": 1.0, field: value})


def test_jacobian_broadcasts_one_speed_per_sample():
    """The pipeline evaluates the model with one Omega per sample (shape (m, 1))."""
    rotor = sanches2013()
    rng = np.random.default_rng(0)
    states, psi, omega = rng.normal(size=(5, 12)) * 1e-3, rng.uniform(0, 6, 5), rng.uniform(28, 34, 5)
    stacked = jacobian(rotor, states, psi, omega[:, None])
    for i in range(5):
        np.testing.assert_array_equal(stacked[i], jacobian(rotor, states[i], psi[i], omega[i]))


def test_a_longer_window_gives_precise_rates_and_a_lag_free_value():
    """Blade 1's stiffness drifts -0.25 %/s from the start (truth: the simulator's aging profile).
    The 5 s trend of a 10 s window reads the rate to about +-0.2 %/s; the trend over the newest
    half of a 30 s window is several times more precise, and with it as ``rate_hint`` the value at
    the newest sample is the window mean moved by ``rate * lag`` (no lag bias) and the reported rate
    is the hint's; both cover the truth within their uncertainty."""
    rotor = sanches2013()
    rate = -0.0025
    samples = simulate(rotor, 30.0, dk=[parse_profile(f"drift:start=0,rate={rate}"), 0.0, 0.0, 0.0])
    short, long = SlidingWindowIdentifier(rotor, 10.0), SlidingWindowIdentifier(rotor, 30.0)
    n = rotor.n_dof
    for lo in range(0, samples.time.size, 500):
        s = slice(lo, lo + 500)
        m = samples.measured[s]
        rows = short.equations.regression(samples.azimuth[s], samples.omega[s], m[:, :n], m[:, n:2 * n], m[:, 2 * n:])
        short.add_regression(samples.time[s], *rows)
        long.add_regression(samples.time[s], *rows)
    alone = short.estimate()
    hint_rate, hint_std = long.rates()
    assert hint_std[0, 0] < 0.3 * alone.stiffness_rate_std[0]
    assert abs(hint_rate[0, 0] - rate) < 4 * hint_std[0, 0]
    hinted = short.estimate(rate_hint=(hint_rate, hint_std))
    truth = rate * samples.time[-1]
    assert hinted.stiffness_rate[0] == hint_rate[0, 0] and hinted.stiffness_rate_std[0] == hint_std[0, 0]
    assert abs(hinted.stiffness_deviation[0] - truth) < 4 * hinted.stiffness_std[0] + 0.002
    # no worse than the short window alone (its mean lags by ~5 s, 1.25 % here; or its noisier trend)
    assert abs(hinted.stiffness_deviation[0] - truth) <= abs(alone.stiffness_deviation[0] - truth) + 0.002
    # a blade without drift keeps a rate consistent with 0
    assert np.all(np.abs(hinted.stiffness_rate[1:]) < 4 * hinted.stiffness_rate_std[1:])


def test_the_window_trend_replaces_the_hint_only_once_their_disagreement_has_lasted():
    """Blade 1's stiffness drifts +2 %/s (a drift the longer window has not seen: the hint says 0
    with a tiny std). The window's own trend disagrees with the hint at once, but the reported rate
    stays the hint's until the disagreement has lasted ``bend_hold_s`` (a quarter of the window);
    from then on the trend's. A break in the disagreement (a call where they agree) starts the
    clock again, and so does a restart of the blade's window (the trend is then a new one)."""
    rotor = sanches2013()
    rate = 0.02
    samples = simulate(rotor, 16.0, dk=[parse_profile(f"drift:start=0,rate={rate}"), 0.0, 0.0, 0.0])
    ident = SlidingWindowIdentifier(rotor, 10.0)
    assert ident.bend_hold_s == pytest.approx(2.5)
    n = rotor.n_dof
    zero_hint = (np.zeros((rotor.n_blades, 3)), np.full((rotor.n_blades, 3), 1e-5))

    def feed(t0, t1):
        s = (samples.time > t0) & (samples.time <= t1)
        m = samples.measured[s]
        ident.update(samples.time[s], samples.azimuth[s], samples.omega[s], m[:, :n], m[:, n:2 * n], m[:, 2 * n:])

    feed(0.0, 10.0)
    own = ident.estimate()
    assert abs(own.stiffness_rate[0] - rate) < 4 * own.stiffness_rate_std[0] < 0.5 * rate  # the trend sees it
    assert ident.estimate(rate_hint=zero_hint).stiffness_rate[0] == 0.0  # disagreement begins: the hint
    feed(10.0, 12.0)
    assert ident.estimate(rate_hint=zero_hint).stiffness_rate[0] == 0.0  # 2 s < 2.5 s: still the hint
    ident.estimate(rate_hint=(np.full((rotor.n_blades, 3), rate), zero_hint[1]))  # they agree: the clock stops
    feed(12.0, 13.0)
    assert ident.estimate(rate_hint=zero_hint).stiffness_rate[0] == 0.0  # a new disagreement
    feed(13.0, 15.6)
    bent = ident.estimate(rate_hint=zero_hint)
    assert bent.stiffness_rate[0] == pytest.approx(ident.estimate().stiffness_rate[0])  # lasted 2.6 s: the trend
    assert bent.stiffness_rate[1] == 0.0  # the other blades agree with the hint
    ident.restart(15.0, [0])
    feed(15.6, 16.0)
    assert ident.estimate(rate_hint=zero_hint).stiffness_rate[0] == 0.0


def test_a_window_of_samples_whose_instruments_are_still_priming_keeps_the_prior():
    """Found by the typical-sensor limit-cycle run: a change detector's newest candidate held one
    sample, with regressors but no instrument yet (``zz`` all 0, ``phiphi`` not), and the 2SLS
    solve raised "Singular matrix" out of the pipeline. Such a window says nothing: the prior."""
    from grstab.identify import iv_posterior
    p = 3
    phi = np.array([0.0, 0.7, 0.05])
    sums = {"zphi": np.zeros((p, p)), "zz": np.zeros((p, p)), "zy": np.zeros(p),
            "phiphi": np.outer(phi, phi), "phiy": phi * 0.2, "yy": np.array(0.04)}
    theta, cov, _ = iv_posterior(sums, np.array(1), np.full(p, 0.5))
    np.testing.assert_allclose(theta, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.diag(cov), 0.25, rtol=1e-9)


def test_the_published_sigma_covers_the_truth_with_the_rate_window():
    """On the model's own data (nominal sanches2013, the simulator's default excitation and white
    noise, the monitor at its defaults) the eight deviations' z = deviation / published sigma have
    an rms near 1 once the 60 s rate window is full. The rate hint comes from a window that holds
    the 10 s window's data, so their errors are correlated; combined as independent, the rms was
    1.20 on this seed (and 1.14 on seed 4; 0.93 and 0.89 with the stds added)."""
    from grstab.ingest import SampleBatch
    from grstab.pipeline import MonitorConfig, MonitorPipeline
    from grstab.simulate import DEFAULT_EXCITATION, DEFAULT_NOISE_STD

    rotor = sanches2013()
    sim = RotorSimulator(rotor, 1e-3, excitation=DEFAULT_EXCITATION, noise_std=DEFAULT_NOISE_STD, seed=3)
    pipe = MonitorPipeline(rotor, MonitorConfig(margin_period_s=0.0))
    z = []
    for second in range(150):
        s = sim.step(1000)
        pipe.ingest(SampleBatch.from_measured(s.time, s.azimuth, s.omega, s.measured))
        found = pipe.identified
        if second >= 60:
            z.append(np.r_[found.stiffness_deviation / found.stiffness_std, found.damping_deviation / found.damping_std])
    rms = float(np.sqrt(np.mean(np.square(z))))
    assert 0.75 < rms < 1.08, rms
