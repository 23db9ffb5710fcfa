"""The model-adequacy tests (grstab.adequacy) and what a misfit does to the levels (grstab.diagnostics,
grstab.pipeline): data the model fits are not flagged, data it does not fit are, and a misfit caps
the model's findings at WARN while the measured growth keeps its ERROR."""
from types import SimpleNamespace

import numpy as np
import pytest

from grstab import adequacy
from grstab.diagnostics import ERROR, WARN, Thresholds, stability_status
from grstab.divergence import Growth
from grstab.pipeline import MarginView, MonitorConfig, MonitorPipeline, SampleBatch
from grstab.presets import sanches2013
from grstab.sensors import channel_slices
from grstab.simulate import DEFAULT_EXCITATION, DEFAULT_INITIAL_LAG_RAD, DEFAULT_NOISE_STD, RotorSimulator

TH = Thresholds()
MISFIT = "misfit: residuals correlate with the hub/speed inputs on blade 2 (p = 1.0e-09)"


def blocks(rng, b=40, n=4, correlated=0.0, input_mean=0.0):
    """Synthetic window blocks: scores (b, n, 3) with block-to-block correlation ``correlated``
    (AR(1) across blocks; the third parameter without signal), input sums (b, n, 3) with mean
    ``input_mean`` standard deviations (the speed input without signal)."""
    kicks = rng.standard_normal((b, n, 3))
    scores = np.empty_like(kicks)
    scores[0] = kicks[0]
    for i in range(1, b):
        scores[i] = correlated * scores[i - 1] + np.sqrt(1 - correlated**2) * kicks[i]
    scores[..., 2] = 0.0
    cross = rng.standard_normal((b, n, 3)) + input_mean
    cross[..., 2] = 0.0
    return scores, cross, np.ones((b, n), dtype=bool), np.full(n, 0.05)


def test_white_blocks_pass_at_about_the_nominal_rate():
    """The p-values of data that fit are about uniform: the share below 0.05 is about 0.05, none below ALPHA."""
    rng = np.random.default_rng(0)
    fits = [adequacy.check(*blocks(rng)) for _ in range(150)]
    white = np.concatenate([f.whiteness_p for f in fits])
    inputs = np.concatenate([f.input_p for f in fits])
    for p in (white, inputs):
        assert 0.02 < np.mean(p < 0.05) < 0.09
        assert p.min() > adequacy.ALPHA
    assert all(f.status == "ok" for f in fits)


def test_correlated_scores_and_input_correlation_fail_and_are_named():
    rng = np.random.default_rng(1)
    fit = adequacy.check(*blocks(rng, correlated=0.9))
    assert np.all(fit.whiteness_p < adequacy.ALPHA)
    assert fit.status.startswith("misfit: residuals not white on blade 1 (p = ")
    fit = adequacy.check(*blocks(rng, input_mean=2.0))
    assert np.all(fit.input_p < adequacy.ALPHA) and "residuals correlate with the hub/speed inputs on blade 4" in fit.status


def test_too_few_blocks_or_exact_data_are_not_tested():
    rng = np.random.default_rng(2)
    scores, cross, live, relative = blocks(rng, correlated=0.95, input_mean=3.0)
    live[:30, 1] = False  # blade 2: 10 blocks since a restart
    relative[2] = 1e-12  # blade 3: the integrator's accuracy
    fit = adequacy.check(scores, cross, live, relative)
    assert np.isnan(fit.whiteness_p[[1, 2]]).all() and np.isnan(fit.input_p[[1, 2]]).all()
    assert np.all(fit.input_p[[0, 3]] < adequacy.ALPHA)


def lce(largest):
    return SimpleNamespace(exponents=np.array([largest, largest, -0.4, -0.4]), converged=True,
                           regime="stable" if largest < -0.01 else "unstable", sample_count=5000, window_s=10.0)


@pytest.mark.parametrize("lce_largest, margins, growth, level, words", [
    (-0.09, {"stiffness": MarginView(0.3, 0.98, None, 0.0)}, None, WARN, "model does not fit the data: residuals"),
    (-0.09, {"stiffness": MarginView(-0.01, 0.98, None, 0.0)}, None, WARN, "margin gone"),  # no ERROR from the model
    (+0.2, {}, None, WARN, "unstable"),  # nor from the model's LCE
    (-0.09, {"stiffness": MarginView(0.3, 0.98, None, 0.0)},
     Growth(rate=0.1, rate_std=0.001, r2=0.999, span_s=4.75, diverging=True), ERROR, "diverging"),  # measured
])
def test_a_misfit_caps_the_model_at_warn_and_keeps_the_measured_growth(lce_largest, margins, growth, level, words):
    status = stability_status(lce(lce_largest), margins, 0.0, TH, growth=growth, model_identified=False,
                              model_fit=MISFIT)
    assert status.level == level and words in status.message
    assert dict(status.values)["model_fit"] == MISFIT
    fitting = stability_status(lce(lce_largest), margins, 0.0, TH, growth=growth, model_fit="ok")
    assert dict(fitting.values)["model_fit"] == "ok" and "model does not fit" not in fitting.message


def monitor_run(seed, seconds=16, hub_x_sign=1.0):
    """A healthy sanches2013 rotor, ideal sensors; the monitor's levels and model_fit per second
    after the first 12 s. ``hub_x_sign`` -1: the x accelerometer is wired with the wrong sign."""
    rotor = sanches2013()
    state0 = np.zeros(rotor.n_states)
    state0[2] = DEFAULT_INITIAL_LAG_RAD
    sim = RotorSimulator(rotor, 1e-3, excitation=DEFAULT_EXCITATION, seed=seed, initial_state=state0,
                         noise_std=DEFAULT_NOISE_STD)
    pipeline = MonitorPipeline(rotor, MonitorConfig(margin_period_s=0.0))
    x_column = channel_slices(rotor.n_blades)["hub_acceleration"].start
    out = []
    for second in range(seconds):
        s = sim.step(1000)
        measured = s.measured.copy()
        measured[:, x_column] *= hub_x_sign
        pipeline.ingest(SampleBatch.from_measured(s.time, s.measured_azimuth, s.measured_omega, measured))
        if second >= 12:
            stability = pipeline.statuses()[0]
            out.append((stability.level, stability.message, dict(stability.values).get("model_fit")))
    return out


@pytest.mark.parametrize("seed", [1, 2])
def test_data_the_model_fits_are_not_flagged(seed):
    assert all(fit == "ok" for _, _, fit in monitor_run(seed))


def test_a_hub_accelerometer_of_the_wrong_sign_is_a_misfit_and_never_an_error():
    run = monitor_run(1, hub_x_sign=-1.0)
    assert all(fit.startswith("misfit: residuals correlate with the hub/speed inputs") for _, _, fit in run), run
    assert all(level == WARN and "model does not fit the data" in message for level, message, _ in run), run
