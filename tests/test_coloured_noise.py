"""Coloured sensor noise (grstab.sensors ``noise_corner_hz``) and the identification's noise model
for it (grstab.identify: block-score covariance; grstab.changepoint: its variance inflation)."""
import math
import time

import numpy as np
import pytest

from grstab import diagnostics
from grstab.identify import SlidingWindowIdentifier, iv_posterior
from grstab.pipeline import MonitorConfig, MonitorPipeline, SampleBatch
from grstab.presets import sanches2013
from grstab.sensors import PRESETS, SensorError, SensorStage, channel_slices, coloured_sensors
from grstab.simulate import DEFAULT_EXCITATION, DEFAULT_INITIAL_LAG_RAD, DEFAULT_NOISE_STD, RotorSimulator

N_BLADES, DT = 4, 1e-3
WIDTH = 3 * (N_BLADES + 2)
SLICES = channel_slices(N_BLADES)


def autocorrelation(x, lag):
    x = x - x.mean(axis=0)
    return float(np.mean(np.sum(x[lag:] * x[:-lag], axis=0) / np.sum(x * x, axis=0)))


def test_coloured_noise_keeps_its_sigma_and_has_the_low_pass_correlation():
    corner = 30.0
    model = PRESETS["ideal"].with_noise_corner_hz({"lag_angle": corner})
    stage = SensorStage(model, N_BLADES, DT, seed=4)
    m = 60_000
    out = stage.measure(np.zeros((m, WIDTH)), np.linspace(0, 100, m), np.full(m, 30.0)).values
    lag = out[:, SLICES["lag_angle"]]
    assert np.allclose(lag.std(axis=0), DEFAULT_NOISE_STD["lag_angle"], rtol=0.06)
    pole = math.exp(-2 * math.pi * corner * DT)  # first-order: correlation pole^lag
    assert autocorrelation(lag, 1) == pytest.approx(pole, abs=0.02)
    assert autocorrelation(lag, 10) == pytest.approx(pole**10, abs=0.03)
    assert abs(autocorrelation(out[:, SLICES["hub_acceleration"]], 1)) < 0.02  # the others stay white


def test_coloured_noise_streams_and_white_noise_is_unchanged():
    model = PRESETS["ideal"].with_noise_corner_hz({"lag_angle": 40.0, "hub_acceleration": 25.0})
    true = np.zeros((3000, WIDTH))
    whole = SensorStage(model, N_BLADES, DT, seed=9).measure(true, np.zeros(3000), np.full(3000, 30.0)).values
    stage = SensorStage(model, N_BLADES, DT, seed=9)
    parts = [stage.measure(true[a:b], np.zeros(b - a), np.full(b - a, 30.0)).values
             for a, b in ((0, 1), (1, 1000), (1000, 3000))]
    assert np.allclose(np.concatenate(parts), whole, rtol=0, atol=1e-15)
    # corner 0 (the default) draws exactly the white noise it always drew
    white = SensorStage(PRESETS["ideal"], N_BLADES, DT, seed=9).measure(true, np.zeros(3000), np.full(3000, 30.0)).values
    expected = np.random.default_rng(np.random.SeedSequence(9)).standard_normal((3000, WIDTH))
    for channel, where in SLICES.items():
        assert np.allclose(white[:, where], expected[:, where] * DEFAULT_NOISE_STD[channel], rtol=0, atol=0)


def test_a_corner_at_or_above_nyquist_is_refused():
    with pytest.raises(SensorError, match="noise_corner_hz of lag_rate: must be below the Nyquist frequency 500"):
        SensorStage(PRESETS["ideal"].with_noise_corner_hz({"lag_rate": 500.0}), N_BLADES, DT)
    with pytest.raises(SensorError, match="noise_corner_hz: must be finite and >= 0"):
        PRESETS["ideal"].with_noise_corner_hz({"lag_rate": -1.0})
    with pytest.raises(SensorError, match="unknown channel 'lag'"):
        PRESETS["ideal"].with_noise_corner_hz({"lag": 10.0})


def synthetic_windows(repetitions, pole, seed=0, seconds=10.0):
    """IV estimates of a known regression (truth 0) with AR(1) equation errors: z-scores of dK, dC
    per blade and window, with the block-score covariance and with the white-error one."""
    rotor = sanches2013()
    rng = np.random.default_rng(seed)
    m, n = int(seconds / DT), rotor.n_blades
    t = DT * np.arange(m)
    robust, white = [], []
    for _ in range(repetitions):
        identifier = SlidingWindowIdentifier(rotor, window_s=seconds)
        # two regressors: narrow-band motion near the lag frequency with random amplitudes (noise-free)
        phase = rng.uniform(0, 2 * np.pi, (n, 2))
        envelope = 1.0 + 0.5 * np.sin(2 * np.pi * 0.2 * t[:, None, None] + phase[None])
        motion = 2 * np.pi * 3.0 * t[:, None] + phase[None, :, 0]
        phi = np.zeros((m, n, 3))
        phi[..., 0], phi[..., 1] = envelope[..., 0] * np.sin(motion), envelope[..., 1] * np.cos(motion)
        e = np.empty((m, n))
        e[0] = rng.standard_normal(n)
        kicks = rng.standard_normal((m, n)) * math.sqrt(1 - pole**2)
        for i in range(1, m):
            e[i] = pole * e[i - 1] + kicks[i]
        identifier.add_regression(t + DT, phi, 0.05 * e)
        found = identifier.estimate()
        robust.append(np.r_[found.stiffness_deviation / found.stiffness_std, found.damping_deviation / found.damping_std])
        sums, count = identifier.block_sums().sums, identifier.sample_count
        total = {name: arr.sum(axis=0) for name, arr in sums.items()}
        theta, cov, _ = iv_posterior(total, np.full(n, count), np.ones(3))
        white.append(np.r_[theta[:, 0] / np.sqrt(cov[:, 0, 0]), theta[:, 1] / np.sqrt(cov[:, 1, 1])])
    return np.concatenate(robust), np.concatenate(white)


def test_the_covariance_holds_for_autocorrelated_equation_errors():
    """AR(1) errors of pole 0.9 (a 17 Hz corner at 1 kHz: 19 times the white variance at the
    motion's 3 Hz): the published sigma covers the estimates' actual spread; the white-error
    sigma is 4 times too small. White errors keep about the white sigma."""
    robust, white = synthetic_windows(12, pole=0.9)
    assert 0.7 < robust.std() < 1.35, robust.std()
    assert white.std() > 3.0, white.std()
    robust_white, _ = synthetic_windows(6, pole=0.0, seed=1)
    assert 0.7 < robust_white.std() < 1.35, robust_white.std()


def test_healthy_rotor_under_coloured_sensors_reads_ok():
    """The issue's sensors (ideal levels x3, coloured at 20-50 Hz, bias, walk, 16 bits) on a healthy
    rotor: no stability or blade alarm after the warm-up, no abrupt change found, the identified
    deviations within 3 published sigmas of the truth (0). bench/coloured_noise.py runs it for
    minutes and several seeds."""
    rotor = sanches2013()
    state0 = np.zeros(rotor.n_states)
    state0[2] = DEFAULT_INITIAL_LAG_RAD
    sim = RotorSimulator(rotor, DT, excitation=DEFAULT_EXCITATION, seed=2, initial_state=state0,
                         sensors=coloured_sensors())
    pipeline = MonitorPipeline(rotor, MonitorConfig())
    for second in range(18):
        s = sim.step(1000)
        pipeline.ingest(SampleBatch.from_measured(s.time, s.measured_azimuth, s.measured_omega, s.measured))
        statuses = pipeline.statuses()
        if second >= 12:
            assert max(st.level for st in statuses[:1 + rotor.n_blades]) == diagnostics.OK, \
                [st.message for st in statuses[:1 + rotor.n_blades]]
            found = pipeline.identified
            assert np.all(np.abs(found.stiffness_deviation) < 3 * found.stiffness_std_calibrated)
            assert np.all(np.abs(found.damping_deviation) < 3 * found.damping_std_calibrated)
    assert pipeline.changes == 0


@pytest.mark.dds
def test_gr_sim_noise_corner_colours_the_published_noise_live(tmp_path):
    """gr_sim_node over DDS (domain 46): ``noise_corner_hz`` colours the ideal preset's noise (the
    lag angles' sample-to-sample correlation that of the low-pass), live back to white, and a
    corner at the Nyquist frequency is refused with the reason."""
    from gr_stability_msgs.msg import RotorState
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from ros_helpers import DdsPeer, start_node, stop_node, wait_until

    class Listener(DdsPeer):
        def __init__(self):
            super().__init__(46, "gr_sim_noise_listener")
            self.states = []
            reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
            self.node.create_subscription(RotorState, "/gr/rotor_state", self.keeper(self.states), reliable)
            self.start()

        def noise_correlation(self, count=2000):
            """Lag-1 autocorrelation of the published lag angles: their 1e-3 rad noise, the rotor
            at rest (no initial lag, no hub force)."""
            assert wait_until(lambda: len(self.states) >= count, 30.0)
            with self.lock:
                angles = np.array([m.lag_angle for m in self.states[-count:]])
            return autocorrelation(angles, 1)

    listener = Listener()
    proc = start_node("gr_sim", "gr_sim_node", listener.env, "-p", "noise_corner_hz:=30.0",
                      "-p", "noise_lag_angle_rad:=0.001", "-p", "initial_lag_rad:=0.0", "-p", "force_std_n:=0.0",
                      log_path=tmp_path / "node.log")
    try:
        assert listener.noise_correlation() == pytest.approx(math.exp(-2 * math.pi * 30.0 * DT), abs=0.05)
        (ok,) = listener.set_parameters("gr_sim", noise_corner_hz=0.0)
        assert ok.successful, ok.reason
        time.sleep(0.5)
        with listener.lock:
            listener.states.clear()
        assert abs(listener.noise_correlation()) < 0.08
        (bad,) = listener.set_parameters("gr_sim", noise_corner_hz=500.0)
        assert not bad.successful and "noise_corner_hz of hub_displacement: must be below the Nyquist" in bad.reason
    finally:
        stop_node(proc)
        listener.close()
